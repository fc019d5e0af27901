"""Strict models read from YAML, with one-line errors that name the file, the line and the key.

The one stack behind the SLAM config (:mod:`legosm.config`) and the bench's scenario files
(``sim.bench.scenario``): strict scalar types (YAML gives real types, so ``"0.8"`` is never a number),
a frozen model base that forbids unknown keys, a YAML reader that keeps node marks (for line numbers) and
rejects duplicate keys, dotted-key overrides, and the formatter that turns a pydantic ValidationError into
``<file>:<line>: <dotted.key.path>: <problem>`` (the line of the offending key or value).

Every function takes the error class to raise (a :class:`legosm.errors.LegosmError` subclass).
"""
from __future__ import annotations

import types
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any, Union, get_args, get_origin

import yaml
from pydantic import AllowInfNan, BaseModel, ConfigDict, Strict, ValidationError
from pydantic_core import PydanticCustomError

__all__ = ["Float", "Int", "Bool", "Str", "StrictModel", "cross_error", "read_yaml_file", "parse_yaml",
           "apply_overrides", "merge_into", "validate_model", "format_errors", "line_of", "show", "num", "kind", "first_line"]

# Strict scalars: YAML gives real types, so "0.8" (a string) or `true` is never a number.
Float = Annotated[float, Strict(), AllowInfNan(False)]
Int = Annotated[int, Strict()]
Bool = Annotated[bool, Strict()]
Str = Annotated[str, Strict()]


def cross_error(key: str, problem: str) -> PydanticCustomError:
    """A cross-field error reported at ``key`` of the model that raises it."""
    return PydanticCustomError("cross_field", "{problem}", {"key": key, "problem": problem})


class StrictModel(BaseModel):
    """Frozen, and unknown keys are errors, at every level."""

    model_config = ConfigDict(extra="forbid", frozen=True)


def read_yaml_file(path: str | Path, error: type[Exception], what: str = "file",
                   empty: str | None = None) -> tuple[yaml.Node | None, dict]:
    """(root node, data) of the YAML mapping in ``path``; ``error`` with a one-line message on any problem.
    An empty file gives ``(None, {})``, or raises ``empty`` (a message) when given."""
    p = Path(path)
    label = str(path)
    if not p.exists():
        raise error(f"{what} not found: {p}")
    if not p.is_file():
        raise error(f"{what} is not a file: {p}")
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{label}: not a UTF-8 text file ({exc.reason} at byte {exc.start})") from None
    except OSError as exc:
        raise error(f"{label}: cannot read: {exc.strerror or exc}") from None
    return parse_yaml(text, label, error, empty=empty)


def parse_yaml(text: str, label: str, error: type[Exception],
               empty: str | None = None) -> tuple[yaml.Node | None, dict]:
    """Compose the node tree (for line numbers) and construct the data from it: a mapping with no duplicate
    keys. An empty document gives ``(None, {})``, or raises ``error(f"{label}:1: {empty}")`` when given."""
    loader = yaml.SafeLoader(text)
    try:
        root = loader.get_single_node()
        if root is None:
            if empty is None:
                return None, {}
            raise error(f"{label}:1: {empty}")
        if not isinstance(root, yaml.MappingNode):
            got = "a list" if isinstance(root, yaml.SequenceNode) else f"the scalar {root.value!r}"
            raise error(f"{label}:{root.start_mark.line + 1}: the top level must be a mapping "
                                f"of keys (got {got})")
        _check_duplicates(root, (), label, error)
        data = loader.construct_document(root)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        n_lines = max(1, len(text.splitlines()))
        line = min(mark.line + 1, n_lines) if mark is not None else 1
        problem = exc.problem or exc.context or "syntax error"
        if exc.context and exc.problem:
            problem = f"{problem} ({exc.context})"
        raise error(f"{label}:{line}: invalid YAML: {first_line(problem)}") from None
    except yaml.YAMLError as exc:
        raise error(f"{label}:1: invalid YAML: {first_line(str(exc))}") from None
    finally:
        loader.dispose()
    return root, data


def _check_duplicates(node: yaml.Node, loc: tuple, label: str, error) -> None:
    if isinstance(node, yaml.MappingNode):
        seen: dict[str, int] = {}
        for k, v in node.value:
            if isinstance(k, yaml.ScalarNode) and k.value != "<<":
                if k.value in seen:
                    raise error(f"{label}:{k.start_mark.line + 1}: {_dotted(loc + (k.value,))}: "
                                        f"duplicate key (first given on line {seen[k.value]})")
                seen[k.value] = k.start_mark.line + 1
            _check_duplicates(v, loc + ((k.value if isinstance(k, yaml.ScalarNode) else "?"),), label, error)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            _check_duplicates(item, loc + (i,), label, error)


def apply_overrides(data: dict, overrides: Mapping[str, Any], locs: list[tuple], label: str,
                    error: type[Exception]) -> dict:
    """``data`` with ``overrides`` applied: a dotted key (``"lidar.noise_sigma_m"``) or a mapping value
    changes nested values. The locations set are appended to ``locs`` (errors there say "(override)")."""
    out = _deep_copy_maps(data)
    for key, value in overrides.items():
        if not isinstance(key, str) or not key:
            raise error(f"{label} (override): override keys must be non-empty strings (got {key!r})")
        parts = tuple(key.split("."))
        target = out
        for i, part in enumerate(parts[:-1]):
            nxt = target.get(part)
            if nxt is None:
                nxt = target[part] = {}
            elif not isinstance(nxt, dict):
                raise error(f"{label} (override): {'.'.join(parts[:i + 1])}: "
                                    f"is not a mapping, cannot set {key}")
            target = nxt
        last = parts[-1]
        if isinstance(value, Mapping) and isinstance(target.get(last), dict):
            merge_into(target[last], value, parts, locs)
        else:
            target[last] = value
            locs.append(parts)
    return out


def merge_into(dst: dict, src: Mapping, prefix: tuple = (), locs: list[tuple] | None = None) -> None:
    """Merge the nested mapping ``src`` into ``dst`` in place (mappings merge, other values replace)."""
    locs = [] if locs is None else locs
    for k, v in src.items():
        if isinstance(v, Mapping) and isinstance(dst.get(k), dict):
            merge_into(dst[k], v, prefix + (k,), locs)
        else:
            dst[k] = v
            locs.append(prefix + (k,))


def _deep_copy_maps(d: dict) -> dict:
    return {k: _deep_copy_maps(v) if isinstance(v, dict) else v for k, v in d.items()}

def validate_model(model: type[BaseModel], data: dict, label: str, error: type[Exception], *,
                   root: yaml.Node | None = None, override_locs: list[tuple] | None = None,
                   key_noun: str = "key", context: dict | None = None):
    """``model.model_validate(data)``, raising ``error`` with the first problem (see :func:`format_errors`)."""
    try:
        return model.model_validate(data, context=context)
    except ValidationError as exc:
        raise error(format_errors(exc, label, root, override_locs or [], model, key_noun)) from None


def format_errors(exc: ValidationError, label: str, root: yaml.Node | None, override_locs: list[tuple],
                  model: type[BaseModel], key_noun: str = "key") -> str:
    """The first error (by line) as ``<file>:<line>: <key.path>: <problem>`` (no line without ``root``).
    ``key_noun`` names what the keys of the model's dict fields are (e.g. "metric")."""
    messages: list[tuple[int, int, str]] = []
    errors = exc.errors()
    # In a union (e.g. route: waypoints | name) report the branch the input was meant for:
    # drop "is not a string" from the str branch when another branch has a finer error.
    finer = [e for e in errors if not (e["type"] == "string_type" and "str" in e["loc"])]
    if finer:
        errors = finer
    for order, err in enumerate(errors):
        loc, problem, anchor = _describe(err, model, key_noun)
        path = _dotted(loc)
        if any(loc[:len(o)] == o for o in override_locs):
            messages.append((-1, order, f"{label} (override): {path}: {problem}"))
            continue
        line = _line_of(root, loc, anchor) if root is not None else None
        where = f"{label}:{line}" if line is not None else label
        messages.append((line if line is not None else 0, order, f"{where}: {path}: {problem}"))
    messages.sort()
    return messages[0][2] if messages else f"{label}: invalid {model.__name__}"


def _describe(err: dict, model: type[BaseModel], key_noun: str) -> tuple[tuple, str, str]:
    """(key loc, short problem, anchor) with anchor 'key', 'value' or 'parent' for the line."""
    typ = err["type"]
    ctx = err.get("ctx") or {}
    got = err.get("input")
    loc = tuple(p for p in err["loc"] if not _is_union_tag(p))

    if loc and loc[-1] == "[key]":  # a bad dict key (e.g. expect: <metric>)
        loc = loc[:-1]
        if typ == "literal_error":
            choices = get_args(_strip(_type_at(model, loc[:-1] + ("[key]",))))
            return loc, f"unknown {key_noun} {loc[-1]!r}; valid {key_noun}s: {', '.join(map(str, choices))}", "key"
        return loc, f"keys must be {key_noun} names (got {show(got)})", "key"
    if typ == "extra_forbidden":
        model = _type_at(model, loc[:-1])
        valid = ", ".join(model.model_fields) if _is_model(model) else "?"
        return loc, f"unknown key; valid keys: {valid}", "key"
    if typ == "invalid_key":
        return loc, f"keys must be strings (got {show(got)})", "key"
    if typ == "missing":
        parent = _type_at(model, loc[:-1])
        if loc and isinstance(loc[-1], int) and _fixed_tuple_len(parent):
            return loc[:-1], f"must be exactly {_fixed_tuple_len(parent)} values [x, y] (got {len(got)})", \
                "value"
        return loc, "missing required key", "parent"
    if typ == "cross_field":
        key = ctx.get("key", "")
        return (loc + (key,) if key else loc), ctx.get("problem", err["msg"]), "value"
    if typ == "literal_error":
        choices = get_args(_strip(_type_at(model, loc)))
        valid = ", ".join(str(c) for c in choices) if choices else str(ctx.get("expected", "?"))
        return loc, f"{show(got)} is not a valid choice; valid: {valid}", "value"
    bounds = {"greater_than": ("gt", ">"), "greater_than_equal": ("ge", ">="),
              "less_than": ("lt", "<"), "less_than_equal": ("le", "<=")}
    if typ in bounds:
        k, op = bounds[typ]
        return loc, f"must be {op} {num(ctx.get(k))} (got {show(got)})", "value"
    if typ in ("too_short", "too_long"):
        fixed = _fixed_tuple_len(_type_at(model, loc))
        n = ctx.get("actual_length", len(got) if hasattr(got, "__len__") else "?")
        if fixed:
            return loc, f"must be exactly {fixed} values [x, y] (got {n})", "value"
        if typ == "too_short":
            return loc, f"must have at least {ctx.get('min_length')} items (got {n})", "value"
        return loc, f"must have at most {ctx.get('max_length')} items (got {n})", "value"
    simple = {
        "float_type": "must be a number", "float_parsing": "must be a number",
        "finite_number": "must be a finite number",
        "int_type": "must be an integer", "int_parsing": "must be an integer",
        "int_from_float": "must be an integer",
        "bool_type": "must be true or false", "bool_parsing": "must be true or false",
        "string_type": "must be a string",
        "tuple_type": "must be a list", "list_type": "must be a list",
        "model_type": "must be a mapping of keys", "model_attributes_type": "must be a mapping of keys",
        "dict_type": "must be a mapping of keys",
        "string_too_short": "must not be empty",
    }
    if typ in simple:
        return loc, f"{simple[typ]} (got {show(got)})", "value"
    msg = err["msg"]
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, "):]
    return loc, first_line(msg), "value"


def line_of(root: yaml.Node, loc: tuple, anchor: str = "value") -> int:
    """1-based line of the key (``anchor="key"``), value or parent mapping at ``loc`` in the YAML tree ``root``
    (the deepest node that exists when ``loc`` goes further)."""
    return _line_of(root, loc, anchor)


def _line_of(root: yaml.Node, loc: tuple, anchor: str) -> int:
    """1-based line of the key / value / parent mapping that ``loc`` points at."""
    # chain[i] = (key node or None, value node) after consuming loc[:i]
    chain: list[tuple[yaml.Node | None, yaml.Node]] = [(None, root)]
    node = root
    for part in loc:
        nxt = None
        if isinstance(node, yaml.MappingNode):
            for k, v in node.value:
                if isinstance(k, yaml.ScalarNode) and k.value == str(part):
                    nxt = (k, v)
        elif isinstance(node, yaml.SequenceNode) and isinstance(part, int) and 0 <= part < len(node.value):
            nxt = (None, node.value[part])
        if nxt is None:
            break
        chain.append(nxt)
        node = nxt[1]
    complete = len(chain) == len(loc) + 1
    if anchor == "parent":
        # the mapping that lacks the key: the line of its own key, or where it starts
        key, value = chain[min(len(loc) - 1, len(chain) - 1)] if loc else chain[0]
        return (key or value).start_mark.line + 1
    key, value = chain[-1]
    if anchor == "key" and complete and key is not None:
        return key.start_mark.line + 1
    if anchor == "value" and complete:
        return value.start_mark.line + 1
    # the deepest node that exists (e.g. a key set by a merge or missing from the file)
    return (key or value).start_mark.line + 1


def _dotted(loc: tuple) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "<top level>"


def _is_union_tag(part: Any) -> bool:
    # pydantic puts the tried member's name in the loc of union errors: 'float', 'tuple[float, float]'
    return isinstance(part, str) and (part in ("float", "int", "str", "bool", "none")
                                      or "[" in part and part != "[key]" or part.startswith("function-"))


def _is_model(tp: Any) -> bool:
    return isinstance(tp, type) and issubclass(tp, BaseModel)


def _strip(tp: Any) -> Any:
    """Remove Annotated and Optional wrappers."""
    while True:
        origin = get_origin(tp)
        if origin is Annotated:
            tp = get_args(tp)[0]
        elif origin is Union or origin is types.UnionType:
            args = [a for a in get_args(tp) if a is not type(None)]
            if len(args) > 1:  # waypoints | route name: follow the structured member
                args = [a for a in args if a is not str]
            if len(args) != 1:
                return tp
            tp = args[0]
        else:
            return tp


def _type_at(tp: Any, loc: tuple) -> Any:
    """The annotation reached by following ``loc`` from ``tp`` (None if it cannot be followed)."""
    for part in loc:
        tp = _strip(tp)
        if _is_model(tp):
            if not isinstance(part, str) or part not in tp.model_fields:
                return None
            tp = tp.model_fields[part].annotation
            continue
        origin, args = get_origin(tp), get_args(tp)
        if origin in (tuple, list) and isinstance(part, int):
            if origin is list or (len(args) == 2 and args[1] is Ellipsis):
                tp = args[0]
            elif part < len(args):
                tp = args[part]
            else:
                return None
        elif origin is dict:
            tp = args[0] if part == "[key]" else args[1]
        else:
            return None
    return _strip(tp)


def _fixed_tuple_len(tp: Any) -> int:
    tp = _strip(tp)
    if get_origin(tp) is tuple:
        args = get_args(tp)
        if args and Ellipsis not in args:
            return len(args)
    return 0


def show(v: Any) -> str:
    """A short YAML-flavoured rendering of a received value."""
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float, str)):
        text = repr(v)
    else:
        try:
            text = yaml.safe_dump(v, default_flow_style=True, width=10**6).strip()
            if text.endswith("\n..."):
                text = text[:-4].strip()
        except yaml.YAMLError:
            text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


def num(x: Any) -> str:
    """A bound as written in a schema: 0 rather than 0.0."""
    if isinstance(x, float) and x.is_integer():
        return str(int(x))
    return str(x)


def kind(v: Any) -> str:
    if isinstance(v, (list, tuple)):
        return "a list"
    return f"{type(v).__name__} {show(v)}"


def first_line(text: str) -> str:
    return " ".join(text.strip().splitlines()[:1]) if text.strip() else text
