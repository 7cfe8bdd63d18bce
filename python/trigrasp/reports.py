"""Plain-text rendering of the reports the native core produces."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

Renderer = Callable[[Mapping[str, Any]], str]


def _format_value(value: float, unit: str) -> str:
    """Format an error value with its unit."""
    return f"{value:.3e} {unit}"


def render_arm_validation(report: Mapping[str, Any]) -> str:
    """Render the arm validation report as text tables, one per path."""
    lines: list[str] = []
    config = report["config"]
    lines.append("Arm validation: plan (analytic IK + cubic PTP) against its replay")
    lines.append(
        f"  sample rate {config['sample_rate_hz']:g} Hz, psi policy {config['solve']['policy']},"
        f" speed scale {config['trajectory']['speed_scale']:g}"
    )
    for path in report["paths"]:
        lines.append("")
        lines.append(f"Path: {path['path']}  ({path['waypoints']} waypoints)")
        lines.append(f"  replay: {path['replay']}")
        lines.append(
            f"  samples {path['samples']}, duration {path['duration_s']:.2f} s,"
            f" psi changes {100 * path['psi_change_share']:.1f} %,"
            f" CS switches {100 * path['cs_switch_share']:.1f} %"
        )
        if path["unsolved"]:
            for index, reason in path["unsolved"]:
                lines.append(f"  UNSOLVED waypoint {index}: {reason}")
        lines.append(f"  {'quantity':<8} {'RMSE':>16} {'max |error|':>16}")
        for q in path["quantities"]:
            lines.append(
                f"  {q['name']:<8} {_format_value(q['rmse'], q['unit']):>16}"
                f" {_format_value(q['max_abs'], q['unit']):>16}"
            )
        lines.append(
            f"  plan at waypoints: position error {path['waypoint_position_error_m']:.3e} m,"
            f" orientation error {path['waypoint_rotation_error_rad']:.3e} rad"
        )
        lines.append(
            "  largest PTP deviation from the straight line between waypoints:"
            f" {path['max_deviation_from_line_m'] * 1000:.1f} mm"
        )
    return "\n".join(lines)


def graspability_text(graspability: Mapping[str, Any]) -> str:
    """The native graspability verdict in one line: ``graspable`` or ``ungraspable: why``."""
    if graspability.get("graspable", True):
        return "graspable"
    return "ungraspable: " + "; ".join(graspability.get("reasons", []))


def render_object_list(listing: Sequence[Mapping[str, Any]]) -> str:
    """Render the object listing as a table (an ungraspable object says why below it)."""
    width = max([16, *(len(o["name"]) for o in listing)])
    header = (
        f"{'name':<{width}} {'family':<9} {'size x*y*z (mm)':<18} {'mass (g)':>8}"
        f" {'pieces':>6} {'material':<10} low"
    )
    lines = [header, "-" * len(header)]
    for o in listing:
        size = "x".join(f"{1000 * v:.0f}" for v in o["size_m"])
        lines.append(
            f"{o['name']:<{width}} {o['family']:<9} {size:<18} {1000 * o['mass_kg']:>8.0f}"
            f" {o['pieces']:>6} {o['material']:<10} {'yes' if o['low'] else ''}"
        )
        verdict = o.get("graspability")
        if verdict is not None and not verdict["graspable"]:
            lines.append(f"  {graspability_text(verdict)}")
    ungraspable = sum(1 for o in listing if not o.get("graspability", {}).get("graspable", True))
    lines.append(
        f"{len(listing)} objects, {sum(o['low'] for o in listing)} low, {ungraspable} ungraspable"
    )
    return "\n".join(lines)


def render_object_import(report: Mapping[str, Any]) -> str:
    """Render a mesh import report."""
    o = report["object"]
    size = " x ".join(f"{1000 * v:.1f}" for v in o["size_m"])
    lines = [
        f"Imported {report['file']} as '{o['name']}'",
        f"  mesh: {report['vertices']} vertices, {report['triangles']} triangles,"
        f" {'watertight' if report['watertight'] else 'NOT watertight'},"
        f" volume {1e6 * report['mesh_volume_m3']:.2f} cm^3",
        f"  convex pieces: {o['pieces']}, volume error {100 * report['volume_error']:.1f} %,"
        f" cache {report['cache']}, {report['build_seconds']:.2f} s",
        f"  size {size} mm, mass {1000 * o['mass_kg']:.1f} g ({o['material']})",
    ]
    repair = report.get("repair")
    if repair is not None and not repair.get("repaired", True):
        lines.insert(2, "  repair: off")
    elif report.get("repairs"):
        lines.insert(2, f"  repaired: {', '.join(report['repairs'])}")
    fallback = report.get("fallback")
    if fallback:
        lines.append(f"  fallback: {fallback['note']}")
    if report["envelope_problem"]:
        lines.append(f"  does not fit the gripper: {report['envelope_problem']}")
    else:
        lines.append("  fits the gripper's envelope")
    if "graspability" in o:
        lines.append(f"  {graspability_text(o['graspability'])}")
    lines += [f"  warning: {w}" for w in report.get("warnings", [])]
    return "\n".join(lines)


def render_object_imports(reports: Sequence[Mapping[str, Any]]) -> str:
    """Render the import reports of ``objects import --objects``, then a count."""
    parts = [render_object_import(r) for r in reports]
    ungraspable = sum(
        1 for r in reports if not r["object"].get("graspability", {}).get("graspable", True)
    )
    parts.append(f"{len(reports)} objects imported, {ungraspable} ungraspable")
    return "\n".join(parts)


def render_empty_close(report: Mapping[str, Any]) -> str:
    """Render the empty-close validation of the simulated gripper."""
    rmse = ", ".join(f"{v:.2f}" for v in report["rmse_deg"])
    worst = ", ".join(f"{v:.2f}" for v in report["max_error_deg"])
    return "\n".join(
        [
            "Gripper empty close against thesis eq. 4.4.4 (links 1, 2, 3)",
            f"  RMSE {rmse} deg; largest error {worst} deg",
            f"  closing time {report['closing_time']:.2f} s over {report['samples']} samples",
        ]
        + [
            f"Closing on {c['case']}: {c['closing_time']:.2f} s, {c['contacts_at_end']} contacts;"
            f" links touched A: {c['sequence'][0]}; B: {c['sequence'][1]}; C: {c['sequence'][2]}"
            for c in report.get("closings", [])
        ]
    )


def render_hold(report: Mapping[str, Any]) -> str:
    """Render the hold validation table."""
    lines = [f"{'object':<16} {'held':<5} {'max mm':>7} {'slip mm':>8}  failure"]
    for row in report["rows"]:
        lines.append(
            f"{row['name']:<16} {'yes' if row['held'] else 'NO':<5}"
            f" {1000 * row['max_displacement']:>7.1f} {1000 * row['slip']:>8.1f}"
            f"  {row.get('failure') or ''}"
        )
    held = sum(r["held"] for r in report["rows"])
    lines.append(f"{held} of {len(report['rows'])} objects held")
    physics = report["physics"]
    lines.append(
        f"physics: {physics['substeps']} substeps, {physics['pgs_iterations']} PGS iterations,"
        f" {1e6 * report['step_time_s']:.0f} us per physics step"
    )
    return "\n".join(lines)


def render_physics_bench(report: Mapping[str, Any]) -> str:
    """Render the physics throughput report."""
    lines = [
        f"Physics: arm scene, {report['timestep_s'] * 1000:g} ms step,"
        f" {report['substeps']} substeps x {report['pgs_iterations']} PGS iterations,"
        f" {report['steps']} steps per mode, one thread"
    ]
    for m in report["modes"]:
        lines.append(
            f"  {m['mode']:<10} {m['us_per_step']:8.1f} us/step  {m['steps_per_second']:8.0f}"
            f" steps/s  real-time factor {m['real_time_factor']:.0f}"
        )
    scenes = report.get("grasp_scene", [])
    if scenes:
        lines.append("Grasp scene: arm, gripper and 60 mm cube; close, squeeze, 0.10 m lift, hold")
    for g in scenes:
        lines.append(
            f"  {g['mode']:<10} {g['us_per_step']:8.1f} us/step over {g['steps']} steps"
            f" (close {g['close_steps']}), real-time factor {g['real_time_factor']:.0f},"
            f" {g['final_phalanx_contacts']} phalanges in contact, cube lifted"
            f" {g['object_lift_m']:.3f} m"
        )
    attempts = report.get("grasp_attempt", [])
    if attempts:
        lines.append(
            "Grasp attempt: the task's close, squeeze, 0.15 m lift and 2 s hold on the cube"
        )
    for a in attempts:
        # Lift and hold steps run on settings of their own only where the physics sets them.
        held = f", {a['held_steps']} on the lift and hold settings" if a["held_steps"] else ""
        lines.append(
            f"  {a['mode']:<10} {a['seconds'] * 1e3:8.1f} ms per attempt (median of"
            f" {a['attempts']}), {a['physics_steps']} of {a['script_steps']} script steps run"
            f" ({a['free_air_steps']} in free air{held}), lifted {a['lifted_m']:.3f} m"
        )
    scripted = report.get("scripted")
    if scripted:
        lines.append(
            f"Scripted planner, {scripted['episodes']} built-ins, one thread:"
            f" {scripted['grasp_attempts_per_second']:.1f} grasp attempts per second"
            f" ({scripted['grasp_attempts']} attempts, {scripted['successes']} lifted,"
            f" {scripted['seconds']:.1f} s)"
        )
    return "\n".join(lines)


def render_evaluation(result: Mapping[str, Any]) -> str:
    """Render an evaluation: overall figures, failure breakdown, per-object table."""
    s = result["summary"]
    lo, hi = s["wilson_95"]
    lines = [
        f"Evaluation of the {result['policy']} policy: {s['episodes']} episodes",
        f"  success {100 * s['success_rate']:.1f} % ({s['successes']}/{s['episodes']}),"
        f" 95 % Wilson interval [{100 * lo:.1f}, {100 * hi:.1f}] %",
        f"  return {s['return']['mean']:.2f} +- {s['return']['std']:.2f},"
        f" length {s['length']['mean']:.1f} steps",
        f"  quality (Algorithm 6) {s['quality']['mean']:.2f} +- {s['quality']['std']:.2f},"
        f" epsilon {s['epsilon']['mean']:.3f} +- {s['epsilon']['std']:.3f}",
        f"  simulated time {s['sim_time_s']:.1f} s",
    ]
    if s["failures"]:
        lines.append(
            "  failures: " + ", ".join(f"{k} {v}" for k, v in sorted(s["failures"].items()))
        )
    lines.append("")
    width = max([18, *(len(o["object"]) for o in s["objects"])])
    lines.append(
        f"  {'object':<{width}} {'success':>9} {'95 % interval':>15} {'return':>8} {'len':>5}"
    )
    for o in s["objects"]:
        a, b = o["wilson_95"]
        lines.append(
            f"  {o['object']:<{width}} {o['successes']:>4}/{o['episodes']:<4}"
            f" {100 * a:>6.1f}-{100 * b:<6.1f}% {o['mean_return']:>8.2f} {o['mean_length']:>5.1f}"
            + (f"  {ungraspable_note(o)}" if o.get("ungraspable") else "")
        )
    return "\n".join(lines)


def ungraspable_note(row: Mapping[str, Any]) -> str:
    """The note of an evaluation row whose object the hand cannot grasp (empty if it can)."""
    reasons = row.get("ungraspable") or []
    if not reasons:
        return ""
    note = "ungraspable: " + "; ".join(reasons)
    some = row.get("ungraspable_episodes", row["episodes"])
    if some < row["episodes"]:
        note += f" (in {some} of {row['episodes']} episodes)"
    return note


def render_env_bench(result: Mapping[str, Any]) -> str:
    """Render ``bench env``: steps per second by batch size, thread scaling, the peer."""
    lines = [
        f"Environment throughput, random actions, {result['steps_per_env']} steps per env,"
        f" {result['cpus']} CPUs",
        f"  {'envs':>5} {'steps/s':>10} {'sim s / wall s':>15} {'episodes':>9} {'grasps':>7}",
    ]
    for r in result["native"]:
        lines.append(
            f"  {r['num_envs']:>5} {r['steps_per_s']:>10.0f} {r['sim_s_per_wall_s']:>15.1f}"
            f" {r['episodes']:>9} {r['grasp_attempts']:>7}"
        )
    t = result["thread_scaling"]
    lines.append(
        f"  {t['num_envs']} envs: 1 thread {t['one_thread_steps_per_s']:.0f} steps/s, all threads"
        f" {t['all_threads_steps_per_s']:.0f} steps/s, speed-up {t['speedup']:.2f}x"
        f" (at most {t['scheduling_bound']:.2f}x on {t['threads']} threads for this work)"
    )
    if "pool_thread_scaling" in result:
        p = result["pool_thread_scaling"]
        lines.append(
            f"  asynchronous pool, {p['num_envs']} envs, batches of {p['batch_size']}, the same"
            f" actions ({p['grasp_attempts']} grasps): 1 thread {p['one_thread_steps_per_s']:.0f}"
            f" steps/s, all threads {p['all_threads_steps_per_s']:.0f} steps/s, speed-up"
            f" {p['speedup']:.2f}x (rounds: {', '.join(f'{x:.2f}' for x in p['round_speedups'])};"
            f" {p['over_batch']:.2f}x the batch on all threads)"
        )
        if "two_processes_speedup" in p:
            lines.append(
                "    the same one-thread job in two processes at once:"
                f" {p['two_processes_speedup']:.2f}x (what this machine's second core gives now)"
            )
    if "scripted_thread_scaling" in result:
        s = result["scripted_thread_scaling"]
        lines.append(
            f"  scripted planner's actions, {s['num_envs']} envs x {s['steps_per_env']} steps"
            f" ({s['grasp_attempts']} grasps): 1 thread {s['one_thread_steps_per_s']:.1f}"
            f" steps/s, all threads {s['all_threads_steps_per_s']:.1f} steps/s,"
            f" speed-up {s['speedup']:.2f}x (at most {s['scheduling_bound']:.2f}x)"
        )
    if "async_vector_env" in result:
        a = result["async_vector_env"]
        lines.append(
            f"  AsyncVectorEnv ({a['num_envs']} subprocesses) {a['steps_per_s']:.0f} steps/s;"
            f" native batch of {a['num_envs']} {a['native_steps_per_s']:.0f} steps/s"
            f" ({a['native_over_async']:.1f}x)"
        )
    return "\n".join(lines)


def render_camera_bench(report: Mapping[str, Any]) -> str:
    """Render the camera frame and perception timing report."""
    return "\n".join(
        [
            f"Camera: {report['width']} x {report['height']} depth frame of the grasp scene"
            f" ({report['colliders']} colliders), {report['frames']} frames,"
            f" {report['threads']} threads",
            f"  frame, one thread      {report['render_one_thread_ms']:8.3f} ms",
            f"  frame, all cores       {report['render_all_cores_ms']:8.3f} ms"
            f"  (one thread / all cores = {report['speedup']:.2f})",
            f"  frame, all cores, table uncached {report['render_uncached_all_cores_ms']:8.3f} ms",
            f"  perception             {report['perception_ms']:8.3f} ms"
            f"  ({report['perception_status']})",
            f"  frame + perception     {report['frame_and_perception_ms']:8.3f} ms",
            *(
                [
                    f"  perception, mug alone  {report['perception_single_object_ms']:8.3f} ms"
                    f"  ({report['perception_single_object_status']})"
                ]
                if "perception_single_object_ms" in report
                else []
            ),
            f"  shaded view, all cores {report['shaded_all_cores_ms']:8.3f} ms",
            f"  Otsu: hand-written {report['otsu_hand_us']:.1f} us,"
            f" imageproc {report['otsu_imageproc_us']:.1f} us",
        ]
    )


def render_replay(result: Mapping[str, Any]) -> str:
    """Render ``trigrasp replay``: the log's channels and the re-simulation verdict."""
    s = result["summary"]
    lines = [
        f"Episode log {s['file']}: {s['messages']} messages, {s['duration_s']:.2f} s simulated",
    ]
    for c in s["channels"]:
        lines.append(f"  {c['topic']:<18} {c['schema']:<26} {c['messages']:>6} messages")
    if result.get("verified"):
        verdict = "bit-identical" if result["identical"] else f"DIFFERS: {result['first_mismatch']}"
        lines.append(
            f"  re-simulated from seed {result['episode_seed']} (object slot {result['object']}):"
            f" {result['steps']} actions, {result['observations_compared']} observations,"
            f" {verdict};"
            f" success {result['success']}, failure {result['failure']}"
        )
    return "\n".join(lines)


def _examples_html(examples: list[dict[str, Any]]) -> str:
    """The re-run episodes: picture and episode log of each, successes then failures."""
    from html import escape

    if not examples:
        return ""
    parts = [
        "<h2>Episodes</h2>",
        "<p>The first successful and failed episodes in record order, re-simulated from their"
        " seed and object (the re-run must end exactly as evaluated): the final scene seen"
        " from an oblique camera (a success: the object held up at the end of the hold) and"
        " the episode log (MCAP; <code>trigrasp replay FILE</code> re-simulates it, Foxglove"
        " shows it in 3D).</p>",
    ]
    for kind, title in (("success", "Successful grasps"), ("failure", "Failed grasps")):
        chosen = [e for e in examples if e["kind"] == kind]
        if not chosen:
            continue
        parts.append(f"<h3>{title}</h3><div class='examples'>")
        for e in chosen:
            outcome = "lift-verified" if e["success"] else f"failed: {e['failure']}"
            warn = (
                ""
                if e.get("reproduced", True)
                else "<br><b>warning: the re-run did not reproduce the evaluated record</b>"
            )
            image, mcap = escape(e["image"], quote=True), escape(e["mcap"], quote=True)
            parts.append(
                f"<figure><a href='{image}'><img src='{image}' width='480'"
                f" alt='{escape(e['object'])}, seed {e['seed']}: {escape(outcome)}'></a>"
                f"<figcaption>{escape(e['object'])}, seed {e['seed']}: {escape(outcome)};"
                f" return {e['episode_return']:.2f}, {e['length']} steps;"
                f" <a href='{mcap}'>episode log (MCAP)</a>{warn}</figcaption></figure>"
            )
        parts.append("</div>")
    return "".join(parts)


def render_evaluation_html(
    result: dict[str, Any],
    baseline: dict[str, Any] | None = None,
    examples: list[dict[str, Any]] | None = None,
) -> str:
    """A self-contained HTML page of an evaluation (and the scripted baseline beside it).

    ``examples`` (from :func:`trigrasp.evaluation.write_examples`) adds the pictures and
    episode logs of re-run episodes, linked by their paths relative to the page.
    """
    from html import escape

    def row_of(name: str, r: dict[str, Any]) -> str:
        s = r["summary"]
        lo, hi = s["wilson_95"]
        fails = ", ".join(f"{k} {v}" for k, v in sorted(s["failures"].items())) or "-"
        return (
            f"<tr><td>{escape(name)}</td><td>{s['successes']}/{s['episodes']}</td>"
            f"<td>{100 * s['success_rate']:.1f} %</td><td>[{100 * lo:.1f}, {100 * hi:.1f}] %</td>"
            f"<td>{s['return']['mean']:.2f} &plusmn; {s['return']['std']:.2f}</td>"
            f"<td>{s['length']['mean']:.1f}</td><td>{s['quality']['mean']:.2f}</td>"
            f"<td>{s['epsilon']['mean']:.3f}</td><td>{escape(fails)}</td></tr>"
        )

    head = (
        "<tr><th>policy</th><th>successes</th><th>success</th><th>95 % Wilson</th>"
        "<th>return</th><th>length</th><th>quality</th><th>epsilon</th><th>failures</th></tr>"
    )
    rows = [row_of(result["policy"], result)]
    if baseline is not None:
        rows.append(row_of("scripted baseline", baseline))
    per_object = []
    base_objects = {o["object"]: o for o in (baseline or {}).get("summary", {}).get("objects", [])}
    for o in result["summary"]["objects"]:
        b = base_objects.get(o["object"])
        fails = ", ".join(f"{k} {v}" for k, v in sorted(o["failures"].items())) or "-"
        scripted = "" if b is None else f"{b['successes']}/{b['episodes']}"
        per_object.append(
            f"<tr><td>{escape(o['object'])}</td><td>{o['successes']}/{o['episodes']}</td>"
            f"<td>{o['mean_return']:.2f}</td><td>{o['mean_length']:.1f}</td>"
            f"<td>{escape(fails)}</td>"
            f"<td>{scripted}</td><td>{escape(ungraspable_note(o)) or 'graspable'}</td></tr>"
        )
    style = (
        "body{font-family:sans-serif;margin:2em}table{border-collapse:collapse}"
        "td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}"
        "td:first-child{text-align:left}"
        ".examples{display:flex;flex-wrap:wrap;gap:1em}figure{margin:0;max-width:480px}"
        "figure img{max-width:100%;height:auto;border:1px solid #ccc}"
    )
    return (
        "<!doctype html><html><head><meta charset='utf-8'><title>TriGrasp evaluation</title>"
        f"<style>{style}</style></head><body>"
        f"<h1>Evaluation of {escape(result['policy'])}</h1>"
        "<p>Lift-verified success on the evaluated objects (lift at least"
        " <code>grasp.success_height</code>, held <code>grasp.hold_time</code>).</p>"
        f"<table>{head}{''.join(rows)}</table><h2>Per object</h2>"
        "<table><tr><th>object</th><th>successes</th><th>return</th><th>length</th>"
        f"<th>failures</th><th>scripted</th><th>graspability</th></tr>{''.join(per_object)}"
        "</table>"
        f"{_examples_html(examples or [])}"
        "</body></html>"
    )


def render_training(state: dict[str, Any]) -> str:
    """Render the end of ``trigrasp train``: the best held-out success and the time to 80 %."""
    best = state["best"]
    return (
        f"best held-out success {100 * best['success_rate']:.1f} % at step"
        f" {best.get('timesteps')}, {best.get('wall_s')} s; first >= 80 %:"
        f" {state.get('time_to_80_s')} s"
    )


def render_bundle(report: dict[str, Any]) -> str:
    """Render ``trigrasp bundle``: the bundled actor's held-out success beside the planner's."""
    lo, hi = report["wilson_95"]
    return (
        f"held-out success {100 * report['success_rate']:.1f} %"
        f" ({report['successes']}/{report['episodes']}),"
        f" 95 % [{100 * lo:.1f}, {100 * hi:.1f}] %; scripted"
        f" {100 * report['scripted_baseline']['success_rate']:.1f} %"
    )


def render_sweep(rows: list[dict[str, Any]], best: dict[str, Any] | None, keys: list[str]) -> str:
    """Render the end of ``trigrasp sweep``: a line per trial and the best trial.

    Each line: the trial, its status, its best held-out success, its steps and time, and
    the values searched (``keys``).
    """

    def percent(value: float | None) -> str:
        return "-" if value is None else f"{100 * value:.1f} %"

    lines = [f"{'trial':<12} {'status':<14} {'best':>8} {'steps':>8} {'time s':>8}  values"]
    for r in rows:
        values = ", ".join(f"{k}={r[k]!r}" for k in keys)
        lines.append(
            f"{r['trial']:<12} {r['status']:<14} {percent(r['best_success_rate']):>8}"
            f" {r['timesteps']:>8} {r['wall_s'] if r['wall_s'] is not None else '-':>8}  {values}"
        )
    if best is not None:
        lines.append(
            f"best: trial {best['trial']}, held-out success {percent(best['best_success_rate'])}"
            f" (run folder {best['run_dir']})"
        )
    return "\n".join(lines)
