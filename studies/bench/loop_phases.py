"""Where a closed-loop step's time goes: ablations of the mission loop, in one run.

The missions of ``studies/bench/mission.py`` (a 45x45 map, 4 dynamic discs each,
the paper's window, every aid on, run for a fixed number of steps) are scanned once
whole and once with each phase of the step replaced by a stand-in of the same shapes
that costs nothing (so the rest of the step does the same work on the same arrays;
the trajectories differ, the steps' count does not). A phase's share is the time it
saves, over the whole step's time:

* ``DWA``: :func:`jaxnav.control.dwa.select_control`;
* ``discs``: activation, the nearest-disc gather and the constant-velocity
  prediction;
* ``guidance``: the key node's line of sight, the route look-ahead
  (:func:`jaxnav.mission.aids.look_ahead`) and key-node switching;
* ``failure classes``: :func:`jaxnav.mission.loop._classify`;
* ``modes``: rotate, wait, evade and back up (:func:`~jaxnav.mission.aids.threats`,
  :func:`~jaxnav.mission.aids.wait_needed`, :func:`~jaxnav.mission.aids.
  flee_command`, :func:`~jaxnav.mission.aids.recovery_command`);
* ``replanning requests``: :func:`~jaxnav.mission.aids.blocked_ahead`;
* ``outputs``: the per-step trajectory row;
* ``corner tables``: forming the clearance map's corner table
  (:func:`jaxnav.control.clearance.prepare`, once per call).

The rest (events, metrics, the carry's update) is what no ablation removes. The
bare DWA step at the same batch is measured in the same run, as is each variant's
XLA cost analysis (flops and bytes accessed of the compiled scan). Every variant is
compiled first and then all are timed in turns (a round times each once; the best
of ``--repeats`` rounds), so the machine's wandering speed weighs on them alike.

Usage: python studies/bench/loop_phases.py [--quick] [--repeats R] [--json FILE]
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import sys
from pathlib import Path

import jax
import jax.numpy as jnp

from jaxnav import batch, presets
from jaxnav.control import clearance, dwa
from jaxnav.maps.clearance import make_clearance_map
from jaxnav.mission import aids as help_
from jaxnav.mission import loop
from jaxnav.mission.planner import Planner
from jaxnav.mission.spec import MissionConfig
from jaxnav.types import Obstacles, State

sys.path.insert(0, str(Path(__file__).parent))
from environment import environment, write_json  # noqa: E402
from mission import _map, make_specs  # noqa: E402  (the bench's own missions)
from timing import best_in_turns  # noqa: E402

ROBOT = presets.paper_robot()
PHASES = (
    "corner tables",
    "DWA",
    "discs",
    "guidance",
    "failure classes",
    "modes",
    "replanning requests",
    "outputs",
)


def _prepared_elsewhere(cmap):
    """The map as if its corner table cost nothing: formed outside the timed call."""
    return cmap._replace(corners=_variant.corners)


def _fake_select(state, target, obstacles, cmap, weights, robot, cfg):
    vels, valid = dwa.sample_controls(state, robot, cfg)
    n = vels.shape[0]
    z = jnp.zeros((n,), jnp.float32)
    info = dwa.DWAInfo(
        vels,
        valid,
        jnp.zeros((n, 4)),
        jnp.zeros((n, 4)),
        z,
        valid,
        z,
        jnp.int32(0),
        jnp.any(valid),
        jnp.zeros((cfg.horizon, 3)),
        z,
    )
    return vels[0], info


def _fake_nearest(seen, gap, k):
    return jax.tree.map(lambda a: a[:k], seen)


def _fake_route_target(pos, idx, route, *args):
    return idx, route.xy[idx], jnp.bool_(True)


def _fake_look_ahead(pos, idx, route, *args, only=None):
    return route.xy[idx], jnp.bool_(True)


@contextlib.contextmanager
def _without(phase: str):
    """Replace ``phase``'s functions by stand-ins while a variant is traced."""
    patches = {
        "DWA": [(loop.dwa, "select_control", _fake_select)],
        "discs": [
            (loop, "_nearest", _fake_nearest),
            (loop, "_obstacle_xy", lambda obs, t_on, t: obs.xy),
        ],
        "guidance": [
            (help_, "route_target", _fake_route_target),
            (help_, "look_ahead", _fake_look_ahead),
            (help_, "segment_clear", lambda *a: jnp.bool_(True)),
            (loop, "_switch", lambda pos, idx, *a: idx),
        ],
        "failure classes": [(loop, "_classify", lambda *a: jnp.int32(0))],
        "modes": [
            (help_, "threats", lambda pos, xy, *a, **k: jnp.zeros(xy.shape[0], bool)),
            (help_, "wait_needed", lambda *a: jnp.bool_(False)),
            (help_, "flee_command", lambda state, info, *a, **k: info.vels[0]),
            (
                help_,
                "recovery_command",
                lambda mode, info, err, w, b: (b, jnp.bool_(True)),
            ),
        ],
        "replanning requests": [(help_, "blocked_ahead", lambda *a: jnp.bool_(False))],
        "corner tables": [(loop, "prepare", _prepared_elsewhere)],
        "outputs": [
            (
                loop,
                "trajectory_row",
                lambda c: jnp.zeros(c.steps.shape + (0,), jnp.float32),
            )
        ],
    }.get(phase, [])
    saved = [(m, n, getattr(m, n)) for m, n, _ in patches]
    try:
        for m, n, f in patches:
            setattr(m, n, f)
        yield
    finally:
        for m, n, f in saved:
            setattr(m, n, f)


def _variant(phase: str | None, cfg, n_steps: int):
    """A freshly jitted scan of ``n_steps`` for a batch, ``phase`` ablated."""

    def run(carry, specs, cmap, weights):
        one = functools.partial(loop.advance, cfg=cfg, n_steps=n_steps)
        return jax.vmap(one, in_axes=(0, 0, None, 0))(carry, specs, cmap, weights)

    with _without(phase or ""):
        fn = jax.jit(run, compiler_options=dwa.LOOP_COMPILER_OPTIONS)
        return fn.lower(*_variant.args).compile()


def _cost(compiled) -> dict:
    ca = compiled.cost_analysis()
    ca = ca[0] if isinstance(ca, list) else ca
    return {
        "flops": float(ca.get("flops", 0.0)),
        "bytes": float(ca.get("bytes accessed", 0.0)),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="B = 64 only, fewer steps")
    ap.add_argument("--json", metavar="FILE", help="write the rows as JSON")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    steps = 30 if args.quick else 100
    grid = _map()
    cmap = make_clearance_map(grid)
    planner = Planner()
    cfg = MissionConfig(
        dwa=planner.dwa_config(presets.paper_config()),
        max_steps=10**6,
        max_key_nodes=32,
    )
    rows = []
    for b in (64,) if args.quick else (64, 1024):
        specs, _ = make_specs(grid, b, cfg, planner)
        specs = jax.tree.map(jnp.asarray, specs)
        carry = jax.vmap(loop.init_carry, in_axes=(0, None))(specs, cmap)
        weights = jax.tree.map(
            lambda a, b=b: jnp.full((b,), a), presets.paper_weights()
        )
        _variant.args = (carry, specs, cmap, weights)
        _variant.corners = jax.jit(clearance.prepare)(cmap).corners
        # every variant compiled first, then all timed in turns
        compiled = {p: _variant(p, cfg, steps) for p in (None, *PHASES)}
        states = State(specs.start.pose, jnp.zeros((b, 2)) + 0.5)
        obs = Obstacles(
            specs.obstacles.xy,
            specs.obstacles.vel,
            specs.obstacles.radius,
            jnp.ones((b, 4), bool),
        )
        targets = specs.keys.xy[:, 0]

        def bare(
            states=states,
            obs=obs,
            targets=targets,
            weights=weights,
            robot=ROBOT,
        ):  # as many bare DWA steps as the scans' steps, one call each
            out = None
            for _ in range(steps):
                out = batch.select_controls_flat(
                    states, targets, obs, cmap, weights, robot, cfg.dwa,
                    with_info=False,
                )  # fmt: skip
            return out

        runs = {p: (lambda f=f: f(*_variant.args)) for p, f in compiled.items()}
        best = best_in_turns({**runs, "bare": bare}, args.repeats)
        t_whole = best[None]
        row = {
            "batch": b,
            "steps": steps,
            "whole_s": t_whole,
            "robot_steps_per_s": b * steps / t_whole,
            "whole_cost": _cost(compiled[None]),
            "phases": {
                p: {"share": (t_whole - best[p]) / t_whole, "seconds": best[p],
                    "cost": _cost(compiled[p])}
                for p in PHASES
            },  # fmt: skip
            "dwa_robot_steps_per_s": b * steps / best["bare"],
        }
        rows.append(row)
        print(
            f"B={b}: the whole step {row['robot_steps_per_s']:.0f} robot-steps/s "
            f"(bare DWA step {row['dwa_robot_steps_per_s']:.0f}, ratio "
            f"{row['robot_steps_per_s'] / row['dwa_robot_steps_per_s']:.2f})"
        )
        rest = 1.0
        for phase, p in row["phases"].items():
            rest -= p["share"]
            print(
                f"  {phase:20s} {100 * p['share']:5.1f} %  (flops "
                f"{p['cost']['flops'] / row['whole_cost']['flops']:.2f}, bytes "
                f"{p['cost']['bytes'] / row['whole_cost']['bytes']:.2f} of the "
                "whole)"
            )
        print(f"  {'the rest':20s} {100 * rest:5.1f} %")
    out = {
        "rows": rows,
        **environment(),
    }
    if args.json:
        write_json(args.json, out)


if __name__ == "__main__":
    main()
