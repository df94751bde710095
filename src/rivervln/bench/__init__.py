"""Benchmarks behind `rivervln bench` and benchmarks/*.py. Each yields lines `name: value unit`.

Figures are single-process (one core); record them with the machine's core count in docs/benchmarks.md.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator

import numpy as np

from rivervln.bench.episode_speed import closed_loop
from rivervln.bench.scaling import scaling
from rivervln.data.builder import PAPER_SCALE, SMALL_SCALE


def _cores() -> str:
    return f"{os.cpu_count()} cores on the machine, 1 used"


def world_generation(seeds: int = 20) -> Iterator[str]:
    from rivervln.world import sample_world

    sample_world(10_000)  # warm imports
    start = time.perf_counter()
    worlds = [sample_world(s) for s in range(seeds)]
    per = (time.perf_counter() - start) / seeds
    yield f"world_generation: {per * 1e3:.1f} ms/world (mean of {seeds} seeds; {_cores()})"
    w = worlds[0]
    rng = np.random.default_rng(0)
    xmin, ymin, xmax, ymax = w.bounds
    poses = np.stack([rng.uniform(xmin, xmax, 5000), rng.uniform(ymin, ymax, 5000),
                      rng.uniform(-np.pi, np.pi, 5000)], -1)
    w.footprint_collides(poses[:10])
    start = time.perf_counter()
    w.footprint_collides(poses)
    yield f"footprint_collision: {(time.perf_counter() - start) / len(poses) * 1e6:.1f} us/pose (batch of 5000)"
    start = time.perf_counter()
    w.clearance(poses[:, :2])
    yield f"clearance_query: {(time.perf_counter() - start) / len(poses) * 1e6:.1f} us/point (batch of 5000)"
    start = time.perf_counter()
    grid = w.occupancy_grid(0.5)
    yield (f"occupancy_grid: {(time.perf_counter() - start) * 1e3:.0f} ms for {grid.shape[0]}x{grid.shape[1]} "
           f"cells at 0.5 m")


def dynamics_control_rtf(repeats: int = 3) -> Iterator[str]:
    """Simulated seconds per wall second: 100 Hz dynamics + 20 Hz LOS guidance and control."""
    from rivervln.vessel import Catamaran, PathFollower, VesselState, simulate

    vessel = Catamaran()
    xs = np.linspace(0.0, 150.0, 301)
    path = np.stack([xs, 10.0 * np.sin(xs / 18.0)], -1)
    best = 0.0
    sim_time = 0.0
    for _ in range(repeats):
        follower = PathFollower(vessel, path)
        start = time.perf_counter()
        traj = simulate(vessel, follower, VesselState(), 300.0, stop=follower.arrived)
        wall = time.perf_counter() - start
        sim_time = float(traj.t[-1])
        best = max(best, sim_time / wall)
    verdict = "meets" if best >= 2000 else ("below goal" if best >= 500 else "NOT DONE (<500x)")
    yield (f"dynamics_control_rtf: {best:.0f} x real time ({sim_time:.0f} s S-curve run, best of {repeats}; "
           f"goal >= 2000x: {verdict}; {_cores()})")


def _published_steady_state(coeffs, t_port: float, t_stbd: float) -> np.ndarray:
    """Root of Fossen's 3-DOF Otter equations (MSS form: 21-point strip sum for cross-flow drag)."""
    from scipy.optimize import fsolve

    c = coeffs
    xs = np.arange(-c.length / 2, c.length / 2 + 1e-9, c.length / 20)  # MSS: for xL = -L/2:dx:L/2

    def f(nu):
        u, v, r = nu
        z = v + xs * r
        ycf = -c.cross_flow * np.sum(np.abs(z) * z) * (c.length / 20)
        ncf = -c.cross_flow * np.sum(xs * np.abs(z) * z) * (c.length / 20)
        return [t_port + t_stbd + (c.mass * (c.x_g * r + v) + c.a22 * v) * r - c.xu * u,
                -(c.mass + c.a11) * u * r - c.yv * v + ycf,
                c.lever * (t_stbd - t_port) - c.mass * c.x_g * u * r - (c.a22 - c.a11) * u * v
                - c.nr * (1 + c.yaw_quadratic * abs(r)) * r + ncf]

    return fsolve(f, [1.0, 0.0, 0.1 * np.sign(t_stbd - t_port)])


def vessel_steady_states() -> Iterator[str]:
    """Steady states of the simulated catamaran against a root solve of the published equations."""
    from rivervln.vessel import Catamaran, ThrusterCommand, VesselState

    vessel = Catamaran()
    c = vessel.coeffs
    cases = {"both_full_forward": (c.n_max, c.n_max), "starboard_only_full": (0.0, c.n_max),
             "port_only_full": (c.n_max, 0.0), "both_full_reverse": (c.n_min, c.n_min)}
    for name, (n1, n2) in cases.items():
        s = VesselState()
        for _ in range(2400):
            s = vessel.step(s, ThrusterCommand(n1, n2), 0.05)
        ref = _published_steady_state(c, vessel.thrust(n1), vessel.thrust(n2))
        radius = f", turning radius {s.speed / abs(s.r):.2f} m" if abs(s.r) > 1e-3 else ""
        yield (f"steady_{name}: u={s.u:.3f} m/s v={s.v:.3f} m/s r={s.r:.3f} rad/s{radius} "
               f"(published equations: u={ref[0]:.3f} v={ref[1]:.3f} r={ref[2]:.3f})")
    s = VesselState(u=2.0)
    x0 = s.x
    while s.u > 0.05:
        s = vessel.step(s, ThrusterCommand(c.n_min, c.n_min), 0.05)
    yield f"crash_stop_from_2mps: {s.x - x0:.2f} m in {s.t:.1f} s (full reverse)"


def render(frames: int = 240) -> Iterator[str]:
    """Median fps of RGB + instance ids + grounding boxes, along the river of a typical world."""
    from rivervln.sensors import CameraModel, Renderer
    from rivervln.sensors.camera import NETWORK_SIZE
    from rivervln.world import sample_world

    world = sample_world(3)
    poses = []
    for leaf in world.leaves():
        line = world.centerline(leaf)
        heading = np.arctan2(np.gradient(line[:, 1]), np.gradient(line[:, 0]))
        idx = np.linspace(0, len(line) - 1, frames // len(world.leaves()) + 1).astype(int)
        poses += [(line[i, 0], line[i, 1], heading[i]) for i in idx]
    for camera in (CameraModel.network(), CameraModel.native()):
        with Renderer(camera) as renderer:
            renderer.load_world(world)
            renderer.randomize(1)
            for pose in poses[:10]:
                renderer.render(pose)
            times = []
            for pose in poses:
                start = time.perf_counter()
                renderer.render(pose)
                times.append(time.perf_counter() - start)
            fps = 1.0 / float(np.median(times))
            goal = ""
            if (camera.width, camera.height) == NETWORK_SIZE:
                verdict = "meets" if fps >= 150 else ("below goal" if fps >= 80 else "NOT DONE (<80)")
                goal = f"; goal >= 150 fps: {verdict}"
            gl = renderer.device
            yield (f"render_{camera.width}x{camera.height}: {fps:.0f} fps (median of {len(times)} frames, RGB + ids "
                   f"+ boxes, {renderer.triangle_count} triangles, {gl}{goal}; {os.cpu_count()} cores)")


def dataset_build(scale: str = SMALL_SCALE, workers: int = 2) -> Iterator[str]:
    """Build a dataset in a temporary directory and report its throughput, extrapolated to the paper scale."""
    import tempfile

    from rivervln.data import SCALES, RiverVLNDataset, build_dataset
    from rivervln.data.stats import dataset_stats

    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        build_dataset(tmp, scale, seed=0, workers=workers, progress=False)
        wall = time.perf_counter() - start
        rows = dataset_stats(RiverVLNDataset(tmp))["rows"]["total"]
    routes = sum(SCALES[scale].values())
    paper = sum(SCALES[PAPER_SCALE].values())
    yield (f"dataset_build_{scale}: {rows['samples'] / wall:.0f} samples/s, {rows['rgb'] / wall:.1f} frames/s "
           f"({routes} routes, {rows['rgb']} frames in {wall:.0f} s, {workers} workers, {os.cpu_count()} cores)")
    yield f"dataset_build_paper_extrapolated: {wall * paper / routes / 60:.1f} min (goal <= 15 min; > 40 is not done)"


def backbone_features(images: int = 64, batch: int = 8, runtime: str = "auto") -> Iterator[str]:
    """Frozen EfficientNet-Lite0 features of 512x288 frames (area-downsampled to the backbone's input):
    the per-frame cost of the feature cache (batched) and of one closed-loop observation (batch 1), on
    the backbone's ``runtime`` ("auto": ONNX Runtime where installed; "torch": eager)."""
    import torch

    from rivervln.perception.backbone import backbone_from_name
    from rivervln.perception.backbone_spec import POLICY_BACKBONE
    from rivervln.sensors.camera import NETWORK_SIZE

    bb = backbone_from_name(POLICY_BACKBONE, runtime=runtime)
    label = "" if runtime == "auto" else f"_{runtime}"
    width, height = NETWORK_SIZE
    frames = np.random.default_rng(0).integers(0, 255, size=(batch, height, width, 3), dtype=np.uint8)
    bb(frames[:2])
    start = time.perf_counter()
    for _ in range(images // batch):
        bb(frames)
    rate = images / (time.perf_counter() - start)
    paper_min = 35367 / rate / 60
    yield (f"backbone_features{label}: {rate:.1f} frames/s ({bb.name} from 512x288 on {bb.runtime}, batch {batch}, "
           f"{torch_threads()} torch threads, {os.cpu_count()} cores; paper scale 35k frames = {paper_min:.0f} min)")
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        times = []
        for _ in range(20):
            t0 = time.perf_counter()
            bb(frames[:1])
            times.append(time.perf_counter() - t0)
    finally:
        torch.set_num_threads(threads)
    yield (f"backbone_single_frame{label}: {np.median(times) * 1e3:.1f} ms/frame (batch 1, 1 thread, {bb.runtime}; "
           "closed loop)")


def policy_latency(decisions: int = 100) -> Iterator[str]:
    """One policy decision with the history's features already cached (batch 1, 1 thread)."""
    import torch

    from rivervln.policies.inputs import PolicyInputs
    from rivervln.policies.modeling import build_policy
    from rivervln.policies.onnx_policy import OnnxPolicy
    from rivervln.policies.processor import IncrementStats
    from rivervln.policies.registry import config_of

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        for method in _one_per_model_kind():
            cfg = config_of(method)
            model = build_policy(cfg, IncrementStats.nominal()).eval()
            x = PolicyInputs(torch.randn(1, cfg.history, cfg.visual_dim * cfg.visual_tokens),
                             torch.randn(1, cfg.history, cfg.motion_dim),
                             torch.ones(1, cfg.history, dtype=torch.bool), torch.randn(1, cfg.text_dim),
                             torch.zeros(1, dtype=torch.long), torch.randn(1, cfg.grounding_dim))
            fast = OnnxPolicy.export(model, cfg)
            for runner in (model, fast) if fast is not None else (model,):
                with torch.inference_mode():
                    for _ in range(5):
                        runner(x)
                    times = []
                    for _ in range(decisions):
                        start = time.perf_counter()
                        runner(x)
                        times.append(time.perf_counter() - start)
                ms = float(np.median(times)) * 1e3
                goal = f"; goal <= 5 ms: {'meets' if ms <= 5 else 'above'}" if method == "pgt-nav" else ""
                label = "" if runner is model else "_onnxruntime"
                yield (f"policy_latency_{method}{label}: {ms:.2f} ms/decision (median of {decisions}, batch 1, "
                       f"1 thread, {'torch' if runner is model else 'onnxruntime'}{goal})")
        yield from terminal_goal_latency(decisions)
    finally:
        torch.set_num_threads(threads)


def terminal_goal_latency(decisions: int = 100) -> Iterator[str]:
    """The executor's terminal goal per stop-phase decision (``planning.terminal.StopGoal`` from a fix of a
    bank landmark, and the safety planner's path there), on a world of seed 3."""
    from rivervln.planning import Executor, SafetyPlanner
    from rivervln.planning.executor import STOP_DECEL
    from rivervln.planning.terminal import TerminalIntent
    from rivervln.tasks.intent import HORIZON
    from rivervln.tasks.plan import Phase
    from rivervln.world import sample_world
    from rivervln.world.chart import ForkChart

    world = sample_world(3, family="urban")
    planner, chart = SafetyPlanner(world), ForkChart(world)
    branch = world.branch(0)
    pose = branch.pose_at(20.0)
    landmark = tuple(branch.point_at(30.0, branch.width_at(30.0) / 2 + 6.0))
    straight = np.tile([1.0, 0.0, 0.0], (HORIZON, 1))
    intent = TerminalIntent(Phase.STOP_NEAR, landmark, phase_aware=True)
    times, plain = [], []
    for _ in range(decisions):
        for out, terminal in ((times, intent), (plain, TerminalIntent(phase_aware=True))):
            ex = Executor(planner, decel=STOP_DECEL, chart=chart)
            start = time.perf_counter()
            ex.execute(pose[:2], float(pose[2]), pose, straight, terminal, 30.0, 1.0)
            out.append(time.perf_counter() - start)
    goal, base = float(np.median(times)) * 1e3, float(np.median(plain)) * 1e3
    yield (f"terminal_goal_latency: {goal:.2f} ms/decision (median of {decisions}: the executor with a stop-near "
           f"fix goal, against {base:.2f} ms without; +{goal - base:.2f} ms; 1 thread)")


def train_throughput(steps: int = 20, batch: int = 32) -> Iterator[str]:
    """Training samples/s of each model: forward, eq. (7) loss, backward and AdamW step (features given)."""
    import torch

    from rivervln.policies.inputs import PolicyInputs
    from rivervln.policies.losses import trajectory_loss
    from rivervln.policies.modeling import build_policy
    from rivervln.policies.processor import IncrementStats
    from rivervln.policies.registry import config_of

    torch.manual_seed(0)
    for method in _one_per_model_kind():
        cfg = config_of(method)
        model = build_policy(cfg, IncrementStats.nominal())
        opt = torch.optim.AdamW(model.parameters(), lr=1e-4)
        x = PolicyInputs(torch.randn(batch, cfg.history, cfg.visual_dim * cfg.visual_tokens),
                         torch.randn(batch, cfg.history, cfg.motion_dim),
                         torch.ones(batch, cfg.history, dtype=torch.bool), torch.randn(batch, cfg.text_dim),
                         torch.randint(0, cfg.phases, (batch,)), torch.randn(batch, cfg.grounding_dim))
        true, visible = torch.randn(batch, cfg.horizon, 3) * 0.1, torch.ones(batch)
        start = None
        for step in range(steps + 2):
            if step == 2:
                start = time.perf_counter()
            loss = trajectory_loss(model(x), true, x.phase, visible)["total"]
            opt.zero_grad()
            loss.backward()
            opt.step()
        rate = steps * batch / (time.perf_counter() - start)
        yield (f"train_throughput_{method}: {rate:.0f} samples/s (model step only, batch {batch}, "
               f"{torch_threads()} threads, {os.cpu_count()} cores)")


def torch_threads() -> int:
    import torch

    return torch.get_num_threads()


BENCHMARKS: dict[str, Callable[[], Iterator[str]]] = {
    "world_generation": world_generation,
    "dynamics_control_rtf": dynamics_control_rtf,
    "vessel_steady_states": vessel_steady_states,
    "render": render,
    "dataset_build": dataset_build,
    "backbone_features": backbone_features,
    "policy_latency": policy_latency,
    "train_throughput": train_throughput,
    "closed_loop": closed_loop,
    "scaling": scaling,
}


def run(name: str) -> Iterator[str]:
    return BENCHMARKS[name]()


def _one_per_model_kind() -> list[str]:
    """One registered method per model class (the ablations share PGT-NAV's), PGT-NAV first."""
    from rivervln.policies.registry import METHODS

    kinds: dict[str, str] = {}
    for m in ("pgt-nav", *METHODS):
        kinds.setdefault(METHODS[m].config().kind, m)
    return list(kinds.values())

