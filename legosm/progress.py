"""One progress bar for every long job of legosm and its bench (SLAM over scans, map building, simulation,
regressions): a transient `rich` bar on stderr, silent when disabled.

    with ProgressBar("slam", total=n, count="{task.completed:.0f}/{task.total:.0f} scans",
                     fields="{task.fields[kf]} keyframes", kf=0, enabled=progress) as bar:
        bar.update(k, kf=keyframes)
"""
from __future__ import annotations

__all__ = ["ProgressBar"]


class ProgressBar:
    """``label``, a bar, ``count`` (a rich format of the task's progress) and ``fields`` (a rich format of the
    named values given as keyword arguments, updated with :meth:`update`), then the elapsed time."""

    def __init__(self, label: str, total: float, *, enabled: bool = True, count: str = "{task.completed:.0f}/"
                 "{task.total:.0f}", fields: str = "", console=None, **initial):
        self.label, self.total, self.enabled = label, total, enabled
        self._count, self._fields, self._console, self._initial = count, fields, console, initial
        self._p = None

    def __enter__(self):
        if self.enabled:
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

            cols = [TextColumn(self.label), BarColumn(), TextColumn(self._count)]
            if self._fields:
                cols.append(TextColumn(self._fields))
            self._p = Progress(*cols, TimeElapsedColumn(), transient=True,
                               **({"console": self._console} if self._console is not None else {}))
            self._p.__enter__()
            self._task = self._p.add_task(self.label, total=self.total, **self._initial)
        return self

    def update(self, completed: float | None = None, *, advance: float | None = None, **fields) -> None:
        """Set the progress to ``completed`` (or move it by ``advance``) and the named fields."""
        if self._p is not None:
            kw = {} if completed is None else {"completed": min(completed, self.total)}
            if advance is not None:
                kw["advance"] = advance
            self._p.update(self._task, **kw, **fields)

    def __exit__(self, *exc):
        if self._p is not None:
            self._p.__exit__(*exc)
        return False
