"""legosm.progress.ProgressBar: the one progress bar of the CLIs."""
import io

from rich.console import Console

from legosm.progress import ProgressBar


def test_bar_reports_progress_and_fields_and_is_silent_when_disabled():
    out = io.StringIO()
    console = Console(file=out, force_terminal=True, width=120)
    with ProgressBar("slam", 10, fields="{task.fields[kf]} keyframes", kf=0, console=console) as bar:
        bar.update(4, kf=2)
        bar.update(advance=20)  # clipped nowhere: advance is rich's
        assert bar._p.tasks[0].completed == 24 and bar._p.tasks[0].fields["kf"] == 2
    with ProgressBar("quiet", 5, enabled=False) as bar:
        bar.update(3)
        assert bar._p is None
    bar = ProgressBar("x", 5, console=console)
    with bar:
        bar.update(9)
        assert bar._p.tasks[0].completed == 5  # completed is capped at the total
