"""Evaluation artefacts (pictures and episode logs of re-run episodes, report.html) and the
training plots of ``trigrasp report``, without torch."""

import json
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from trigrasp import _native
from trigrasp.cli import main
from trigrasp.evaluation import select_examples

BUNDLED = Path(__file__).resolve().parents[2] / "policies" / "td3_grasp"


def png_colours(path: Path) -> tuple[int, int, int]:
    """Width, height and number of distinct colours of an 8-bit RGB or RGBA PNG."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    pos, idat, header = 8, b"", None
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind, body = data[pos + 4 : pos + 8], data[pos + 8 : pos + 8 + length]
        crc = struct.unpack(">I", data[pos + 8 + length : pos + 12 + length])[0]
        assert zlib.crc32(kind + body) == crc, f"{path}: bad CRC in {kind!r}"
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat += body
        pos += 12 + length
    assert header is not None
    width, height, depth, colour, _, _, interlace = header
    assert depth == 8 and colour in (2, 6) and interlace == 0, header
    bpp = 3 if colour == 2 else 4
    raw = zlib.decompress(idat)
    stride = width * bpp
    prev = bytearray(stride)
    colours = set()
    for y in range(height):
        f, pos = raw[y * (stride + 1)], y * (stride + 1) + 1
        line = bytearray(raw[pos : pos + stride])
        if f == 1:
            for x in range(bpp, stride):
                line[x] = (line[x] + line[x - bpp]) & 0xFF
        elif f == 2:
            line = bytearray((a + b) & 0xFF for a, b in zip(line, prev, strict=True))
        elif f == 3:
            for x in range(stride):
                a = line[x - bpp] if x >= bpp else 0
                line[x] = (line[x] + ((a + prev[x]) >> 1)) & 0xFF
        elif f == 4:
            for x in range(stride):
                a = line[x - bpp] if x >= bpp else 0
                b = prev[x]
                c = prev[x - bpp] if x >= bpp else 0
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[x] = (line[x] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 0xFF
        colours.update(bytes(line[x : x + 3]) for x in range(0, stride, bpp * 5))
        prev = line
    return width, height, len(colours)


def check_examples(out: Path, summary: dict, per_kind: int = 3) -> list[dict]:
    """Every example of an ``evaluate --out`` folder: picture, log, replay, report link."""
    records = summary["records"]
    examples = summary["examples"]
    assert [e["record_index"] for e in examples] == select_examples(records, per_kind)
    html = (out / "report.html").read_text()
    for e in examples:
        r = records[e["record_index"]]
        assert e["reproduced"], e
        assert (e["object"], e["seed"], e["success"], e["failure"]) == (
            r["object"],
            r["seed"],
            r["success"],
            r["failure"],
        )
        assert e["kind"] == ("success" if r["success"] else "failure")
        # Relative paths, linked from the page.
        assert not Path(e["image"]).is_absolute() and not Path(e["mcap"]).is_absolute()
        assert f"<img src='{e['image']}'" in html
        assert f"href='{e['mcap']}'" in html
        width, height, colours = png_colours(out / e["image"])
        assert (width, height) == (480, 360)
        assert colours > 20, f"{e['image']}: {colours} colours"
        replay = _native.replay(str(out / e["mcap"]))
        assert replay["identical"], replay["first_mismatch"]
        assert replay["episode_seed"] == e["episode_seed"]
        assert (replay["success"], replay["failure"]) == (r["success"], r["failure"])
        assert replay["steps"] == r["length"]
    # Only the examples' files.
    files = sorted(p.name for p in (out / "episodes").iterdir()) if examples else []
    assert files == sorted(Path(e[k]).name for e in examples for k in ("image", "mcap"))
    return examples


def test_evaluate_out_pictures_and_logs_of_the_bundled_policy(tmp_path):
    """The main job's report on a small set: pictures and MCAP logs of the first successes
    and failures, re-run exactly (same record), replaying bit for bit, shown in the page."""
    r = CliRunner().invoke(
        main,
        [
            "evaluate",
            str(BUNDLED / "actor.npz"),
            "--objects",
            "cube_40",
            "--objects",
            "mug",
            "--episodes",
            "1",
            "--no-baseline",
            "--out",
            str(tmp_path),
        ],
    )
    assert r.exit_code == 0, r.output
    summary = json.loads((tmp_path / "summary.json").read_text())
    examples = check_examples(tmp_path, summary)
    assert len(examples) == 2
    assert "Successful grasps" in (tmp_path / "report.html").read_text() or not any(
        e["success"] for e in examples
    )


def test_evaluate_out_failed_grasps_and_replay_command(tmp_path):
    """A policy that only descends fails every episode (deterministically): its failures are
    pictured and logged, the log replays through ``trigrasp replay``; --examples limits."""
    policy = tmp_path / "descend.npz"
    np.savez(
        policy,
        **{
            "layers.0.weight": np.zeros((4, 78), np.float32),
            "layers.0.bias": np.array([0, 0, -10, 0], np.float32),
        },
    )
    out = tmp_path / "out"
    args = ["evaluate", str(policy), "--objects", "mug", "--episodes", "2", "--no-baseline"]
    r = CliRunner().invoke(main, [*args, "--examples", "1", "--out", str(out)])
    assert r.exit_code == 0, r.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["summary"]["successes"] == 0
    (example,) = check_examples(out, summary, per_kind=1)
    assert example["kind"] == "failure" and example["record_index"] == 0
    html = (out / "report.html").read_text()
    assert "Failed grasps" in html and "Successful grasps" not in html
    r = CliRunner().invoke(main, ["replay", str(out / example["mcap"])])
    assert r.exit_code == 0, r.output
    assert "bit-identical" in r.output and f"failure {example['failure']}" in r.output
    none = tmp_path / "none"
    r = CliRunner().invoke(main, [*args, "--examples", "0", "--out", str(none)])
    assert r.exit_code == 0, r.output
    assert json.loads((none / "summary.json").read_text())["examples"] == []
    assert not (none / "episodes").exists()
    assert "<img" not in (none / "report.html").read_text()


def test_render_episodes_refuses_bad_requests():
    with pytest.raises(_native.InvalidInputError, match="teapot"):
        _native.render_episodes(
            '{"objects": ["mug"]}', "scripted", '[{"seed": 0, "object": "teapot"}]'
        )
    with pytest.raises(_native.InvalidInputError, match="requests_json"):
        _native.render_episodes("{}", "scripted", '[{"seed": 0}]')
    with pytest.raises(_native.InvalidInputError, match="width"):
        _native.render_episodes("{}", "scripted", "[]", width=1)


def _write_run_logs(run: Path) -> None:
    """A run folder's logs as SB3 and the training loop write them: an interrupted
    progress log (kept as progress.1.csv), the resumed one, and curve.json."""
    tb = run / "tb"
    tb.mkdir(parents=True)
    keys = [
        "time/total_timesteps",
        "time/time_elapsed",
        "time/run_wall_s",
        "train/actor_loss",
        "train/critic_loss",
        "rollout/ep_rew_mean",
        "rollout/ep_len_mean",
    ]

    def rows(steps):
        out = [",".join(keys)]
        for n in steps:
            loss = "" if n < 100 else f"{-1 - n / 1000}"
            out.append(f"{n},{n / 10},{30 + n / 10},{loss},{1 / (1 + n)},{n / 50},{20 - n / 100}")
        return "\n".join(out) + "\n"

    # Interrupted at step 300 after a checkpoint at 200: its rows from 200 on are repeated.
    (tb / "progress.1.csv").write_text(rows([50, 100, 150, 200, 250, 300]))
    (tb / "progress.csv").write_text(rows([200, 250, 300, 350, 400]))
    curve = [
        {
            "timesteps": n,
            "wall_s": 30 + n / 10,
            "episodes": 4,
            "successes": k,
            "success_rate": k / 4,
            "wilson_95": [0.1, 0.9],
            "mean_return": 10.0 + k,
            "std_return": 1.5,
            "mean_length": 12.0 - k,
            "std_length": 2.0,
            "failures": {},
        }
        for n, k in ((0, 1), (200, 2), (400, 4))
    ]
    (run / "curve.json").write_text(json.dumps(curve))


def test_report_writes_the_training_plots(tmp_path):
    pytest.importorskip("matplotlib")
    from trigrasp.plots import PLOTS, read_progress

    run = tmp_path / "run"
    _write_run_logs(run)
    rows = read_progress(run)
    assert [r["time/total_timesteps"] for r in rows] == [50, 100, 150, 200, 250, 300, 350, 400]
    r = CliRunner().invoke(main, ["report", str(run)])
    assert r.exit_code == 0, r.output
    for name in (*PLOTS, "curve.png"):
        assert f"wrote {run / name}" in r.output
        width, height, colours = png_colours(run / name)
        assert width > 500 and height > 300
        assert colours > 5, f"{name}: {colours} colours"
    empty = tmp_path / "empty"
    empty.mkdir()
    r = CliRunner().invoke(main, ["report", str(empty)])
    assert r.exit_code != 0 and "no tb/progress.csv" in r.output


def _write_curve(run: Path, rates: list[float], episodes: int = 48) -> None:
    run.mkdir(parents=True)
    curve = [
        {
            "timesteps": 1000 * i,
            "wall_s": 60.0 * (i + 1),
            "episodes": episodes,
            "successes": round(r * episodes),
            "success_rate": r,
        }
        for i, r in enumerate(rates)
    ]
    (run / "curve.json").write_text(json.dumps(curve))


def test_report_pools_the_curves_of_several_seeds(tmp_path):
    pytest.importorskip("matplotlib")
    from trigrasp.plots import seed_curves

    runs = [tmp_path / f"seed{i}" for i in range(3)]
    _write_curve(runs[0], [0.75, 0.70, 0.80, 0.85])
    _write_curve(runs[1], [0.75, 0.75, 0.85, 0.90])
    _write_curve(runs[2], [0.75, 0.65, 0.75])
    s = seed_curves(runs)
    # Only the steps every run evaluated are pooled.
    assert [p["timesteps"] for p in s["points"]] == [0, 1000, 2000]
    second = s["points"][1]
    assert second["success_rates"] == [0.70, 0.75, 0.65]
    assert second["mean"] == pytest.approx(0.70)
    assert second["std"] == pytest.approx((2 * 0.05**2 / 3) ** 0.5)
    assert (second["min"], second["max"]) == (0.65, 0.75)
    assert s["start"]["mean"] == pytest.approx(0.75)
    # The first mean above the start: step 2000 (0.8), not step 1000 (0.7).
    assert s["beats_start"] == {"timesteps": 2000, "wall_s": 180.0}

    out = tmp_path / "pooled"
    r = CliRunner().invoke(main, ["report", *map(str, runs), "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "first above the start at step 2000 (3.0 min)" in r.output
    assert json.loads((out / "seed_curves.json").read_text())["points"][1]["mean"] == (
        pytest.approx(0.70)
    )
    width, _, colours = png_colours(out / "seed_curves.png")
    assert width > 500 and colours > 5

    r = CliRunner().invoke(main, ["report", *map(str, runs)])
    assert r.exit_code != 0 and "--out" in r.output
    odd = tmp_path / "odd"
    _write_curve(odd, [0.5, 0.6], episodes=24)
    r = CliRunner().invoke(main, ["report", str(runs[0]), str(odd), "--out", str(out)])
    assert r.exit_code != 0 and "different numbers of episodes" in r.output
