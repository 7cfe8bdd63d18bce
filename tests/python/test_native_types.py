"""The native core's results against its type stubs (``python/trigrasp/_native.pyi``).

The stub must name exactly what the extension exports, and the reports the core returns as
Python objects must have the keys of their TypedDicts, nested included, with floats, ints,
strings and lists where the stub says so.
"""

import ast
import json
import math
import types
from pathlib import Path

import pytest

from trigrasp import _native

# The stub of the source tree (the one being edited); the installed copy outside a checkout.
STUB = Path(__file__).resolve().parents[2] / "python" / "trigrasp" / "_native.pyi"
if not STUB.is_file():
    STUB = Path(_native.__file__).with_name("_native.pyi")


def _stub() -> ast.Module:
    return ast.parse(STUB.read_text())


def _typed_dicts() -> dict[str, dict[str, ast.expr]]:
    """Every TypedDict of the stub: its fields and their annotations."""
    out = {}
    for node in _stub().body:
        if isinstance(node, ast.ClassDef) and any(
            isinstance(b, ast.Name) and b.id == "TypedDict" for b in node.bases
        ):
            out[node.name] = {
                n.target.id: n.annotation
                for n in node.body
                if isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name)
            }
    return out


TYPED_DICTS = _typed_dicts()
ALIASES = {
    node.targets[0].id: node.value
    for node in _stub().body
    if isinstance(node, ast.Assign) and isinstance(node.targets[0], ast.Name)
}


def check(value: object, annotation: ast.expr, where: str) -> None:
    """Asserts that ``value`` fits the stub's ``annotation`` (as far as JSON-like data goes)."""
    if isinstance(annotation, ast.BinOp) and isinstance(annotation.op, ast.BitOr):
        errors = []
        for option in (annotation.left, annotation.right):
            try:
                check(value, option, where)
                return
            except AssertionError as e:
                errors.append(str(e))
        raise AssertionError(" / ".join(errors))
    if isinstance(annotation, ast.Constant) and annotation.value is None:
        assert value is None, f"{where}: {value!r} is not None"
        return
    if isinstance(annotation, ast.Name):
        name = annotation.id
        if name in TYPED_DICTS:
            assert isinstance(value, dict), f"{where}: {type(value).__name__}, not a dict"
            fields = TYPED_DICTS[name]
            assert list(value) == list(fields), f"{where} ({name}): keys {list(value)}"
            for key, sub in fields.items():
                check(value[key], sub, f"{where}.{key}")
            return
        if name in ALIASES:
            check(value, ALIASES[name], where)
            return
        expected = {"float": float, "int": int, "str": str, "bool": bool}.get(name)
        if name == "Any":
            return
        assert expected is not None, f"{where}: the test does not know {name}"
        if expected is int:
            assert isinstance(value, int) and not isinstance(value, bool), f"{where}: {value!r}"
        else:
            assert isinstance(value, expected), f"{where}: {value!r} is not {name}"
        if expected is float:
            assert math.isfinite(value), f"{where}: {value!r}"
        return
    if isinstance(annotation, ast.Subscript):
        base = ast.unparse(annotation.value)
        args = (
            list(annotation.slice.elts)
            if isinstance(annotation.slice, ast.Tuple)
            else [annotation.slice]
        )
        if base == "list":
            assert isinstance(value, list), f"{where}: {type(value).__name__}, not a list"
            for i, item in enumerate(value):
                check(item, args[0], f"{where}[{i}]")
            return
        if base == "dict":
            assert isinstance(value, dict), f"{where}: {type(value).__name__}, not a dict"
            for key, item in value.items():
                check(key, args[0], f"{where} key")
                check(item, args[1], f"{where}[{key!r}]")
            return
        if base == "Literal":
            allowed = [a.value for a in args if isinstance(a, ast.Constant)]
            assert value in allowed, f"{where}: {value!r} not in {allowed}"
            return
    raise AssertionError(f"{where}: the test does not know {ast.unparse(annotation)}")


def returns(function: str) -> ast.expr:
    """The return annotation of a module-level function of the stub."""
    for node in _stub().body:
        if isinstance(node, ast.FunctionDef) and node.name == function:
            assert node.returns is not None
            return node.returns
    raise AssertionError(f"{function} is not in the stub")


def test_stub_names_exactly_what_the_extension_exports():
    stub = _stub()
    declared = {n.name for n in stub.body if isinstance(n, ast.FunctionDef | ast.ClassDef)} - set(
        TYPED_DICTS
    )
    declared |= {
        n.target.id
        for n in stub.body
        if isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name)
    }
    exported = {
        name
        for name, value in vars(_native).items()
        if not name.startswith("_") and isinstance(value, type | types.BuiltinFunctionType)
    }
    assert declared == exported | {"__version__"}


def test_class_members_are_in_the_stub():
    stub = {n.name: n for n in _stub().body if isinstance(n, ast.ClassDef)}
    classes = (_native.Arm, _native.NativePolicy, _native.GraspBatch, _native.GraspPool)
    for cls in (*classes, _native.GripperServer):
        node = stub[cls.__name__]
        members = {n.name for n in node.body if isinstance(n, ast.FunctionDef)}
        for base in node.bases:
            if isinstance(base, ast.Name) and base.id in stub:
                members |= {n.name for n in stub[base.id].body if isinstance(n, ast.FunctionDef)}
        public = {m for m in dir(cls) if not m.startswith("_")}
        assert public == members - {"__init__"}, cls.__name__


def test_reports_have_the_shapes_of_their_typed_dicts(tmp_path):
    check(_native.validate_arm(), returns("validate_arm"), "validate_arm")
    report, text = _native.bench_ik(20, repeats=1)
    check(report, returns("bench_ik").slice.elts[0], "bench_ik")
    assert text.startswith("IK benchmark")
    check(_native.objects_list(), returns("objects_list"), "objects_list")
    check(_native.vhacd_params('{"resolution": 32}'), returns("vhacd_params"), "vhacd_params")
    check(_native.perceive("mug"), returns("perceive"), "perceive")
    check(_native.perceive("mug", x=3.0), returns("perceive"), "perceive (nothing in view)")
    config = '{"objects": ["cube_60"]}'
    records = _native.evaluate_scripted(config, 1, 0)
    check(records, returns("evaluate_scripted"), "evaluate_scripted")
    log = tmp_path / "episode.mcap"
    request = {"seed": records[0]["seed"], "object": "cube_60", "image": None, "mcap": str(log)}
    reruns = _native.render_episodes(config, "scripted", json.dumps([request]), 32, 32)
    check(reruns, returns("render_episodes"), "render_episodes")
    assert reruns[0]["record"] == records[0]
    check(_native.mcap_summary(str(log)), returns("mcap_summary"), "mcap_summary")
    check(_native.replay(log), returns("replay"), "replay")
    check(_native.bench_physics(100), returns("bench_physics"), "bench_physics")
    server = _native.GripperServer(port=0, mode="stepped")
    stats = ast.Name(id="GripperServerStats")
    check(server.stats(), stats, "GripperServer.stats")
    check(server.close(), stats, "GripperServer.close")


@pytest.mark.parametrize("config", ["{}", '{"objects": ["mug"], "max_steps": 7}'])
def test_the_resolved_configuration_reads_back_as_itself(config):
    batch = _native.GraspBatch(config, 1, 0)
    resolved = batch.config
    assert isinstance(resolved, dict) and "physics" in resolved
    assert _native.GraspBatch(json.dumps(resolved), 1, 0).config == resolved


def test_the_checker_catches_a_wrong_shape():
    with pytest.raises(AssertionError, match="keys"):
        check({"status": "ok", "blobs": 1}, returns("perceive"), "missing estimate")
    with pytest.raises(AssertionError, match="not float"):
        check([{"x": 1}], ast.parse("list[float]", mode="eval").body, "ints")
