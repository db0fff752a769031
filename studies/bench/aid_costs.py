"""What each part of a closed-loop step costs on its own, beside the DWA step.

The loop's ablations (``studies/bench/loop_phases.py``) time the whole scan with one
phase removed, and on this 2-core CPU their differences drown in the machine's
noise. Here each per-robot function of the step runs alone, vmapped over the
missions of ``studies/bench/mission.py`` (a 45x45 map, 4 discs each, the paper's
window, every aid's defaults) in a scan of ``--steps`` steps, and its time per step
is set beside the DWA's (:func:`jaxnav.control.dwa.select_control`, with the info
the loop reads) measured the same way in the same run, in turns (a round times each
row once; the best of ``--repeats`` rounds):

* ``look_ahead``: the route look-ahead point's search
  (:func:`jaxnav.mission.aids.look_ahead`), all :data:`~jaxnav.mission.aids.N_AHEAD`
  points, and gated as the loop runs it (the far points only where the look-ahead
  reaches them: here at the planner's defaults and the paper robot's 0.5 m/s, no
  robot does);
* ``segment_clear``: the key node's line of sight;
* ``wait_needed``, ``threats``, ``blocked_ahead``: the discs' tests;
* ``route_index``: the nearest route point ahead;
* ``switch``: key-node switching (16 clearance reads);
* ``lookup``: one clearance read.

Usage: python studies/bench/aid_costs.py [--batch B] [--steps N] [--repeats R]
[--json FILE]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import jax
import jax.numpy as jnp

from jaxnav import gate, presets
from jaxnav.control import dwa
from jaxnav.control.clearance import lookup_clearance, prepare
from jaxnav.maps.clearance import make_clearance_map
from jaxnav.mission import aids, loop
from jaxnav.mission.planner import Planner
from jaxnav.mission.spec import MissionConfig
from jaxnav.types import Obstacles, State

sys.path.insert(0, str(Path(__file__).parent))
from environment import environment, write_json  # noqa: E402
from mission import _map, make_specs  # noqa: E402  (the bench's own missions)
from timing import best_in_turns  # noqa: E402

ROBOT = presets.paper_robot()


def _gated(pred, fn, default, *args):
    return gate.when(pred, fn, default, *args, share=loop._GATHER_SHARE)


def _parts(cfg, need, reach):
    """name -> per-robot function of (cmap, pos, inputs)."""

    def select(cm, pos, x):
        state = x["state"]._replace(pose=x["state"].pose.at[:2].set(pos))
        return dwa.select_control(state, x["target"], x["obs"], cm, x["weights"],
                                  ROBOT, cfg.dwa)  # fmt: skip

    def look(only):
        def fn(cm, pos, x):
            return aids.look_ahead(pos, jnp.int32(0), x["route"], cm, need, x["xy"],
                                   x["radius"], x["on"], reach, only=only)  # fmt: skip

        return fn

    return {
        "DWA (select_control)": select,
        f"look_ahead, all {aids.N_AHEAD} points": look(None),
        "look_ahead, gated": look(_gated),
        "segment_clear (key node)": lambda cm, pos, x: aids.segment_clear(
            cm, pos, x["target"], need, x["xy"], x["radius"], x["on"]
        ),
        "wait_needed": lambda cm, pos, x: aids.wait_needed(
            pos, x["target"], x["xy"], x["vel"], x["radius"], x["on"], need
        ),
        "threats": lambda cm, pos, x: aids.threats(
            pos, x["xy"], x["vel"], x["radius"], x["on"], need
        ),
        "blocked_ahead": lambda cm, pos, x: aids.blocked_ahead(
            jnp.int32(0), x["route"], x["xy"], x["vel"], x["radius"], x["on"], need
        ),
        "route_index": lambda cm, pos, x: aids.route_index(
            pos, jnp.int32(0), x["route"]
        ),
        "switch (key nodes)": lambda cm, pos, x: loop._switch(
            pos, jnp.int32(0), x["keys"], cm, ROBOT, 0.3
        ),
        "lookup (one read)": lambda cm, pos, x: lookup_clearance(cm, pos),
    }


def _scan(fn, cmap, n_steps: int):
    """A jitted scan of ``fn`` over the batch: each step moves the robots by a
    step-dependent 0.1 mm (no step is the previous one) and reads every output."""

    @jax.jit
    def run(pos, inputs):
        cm = prepare(cmap)
        many = jax.vmap(lambda p, x: fn(cm, p, x))

        def body(c, _):
            out = many(pos + c[:, None] * 1e-4, inputs)
            leaves = jax.tree.leaves(out)
            s = sum(jnp.sum(jnp.reshape(o, (o.shape[0], -1)).astype(jnp.float32),
                            axis=1) for o in leaves)  # fmt: skip
            return c + 0.0 * s + 1.0, None

        return jax.lax.scan(body, jnp.zeros(pos.shape[:1]), None, length=n_steps)[0]

    return run


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=1024)
    ap.add_argument("--steps", type=int, default=50)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", metavar="FILE", help="write the rows as JSON")
    args = ap.parse_args()
    b = args.batch
    grid = _map()
    cmap = make_clearance_map(grid)
    planner = Planner()
    cfg = MissionConfig(dwa=planner.dwa_config(presets.paper_config()),
                        max_steps=200, max_key_nodes=32)  # fmt: skip
    specs, _ = make_specs(grid, b, cfg, planner)
    specs = jax.tree.map(jnp.asarray, specs)
    obs = specs.obstacles
    on = jnp.ones(obs.radius.shape, bool)
    inputs = {
        "state": State(specs.start.pose, jnp.zeros((b, 2)) + 0.5),
        "target": specs.keys.xy[:, 1],
        "obs": Obstacles(xy=obs.xy, vel=obs.vel, radius=obs.radius, active=on),
        "weights": jax.tree.map(lambda a: jnp.full((b,), a), presets.paper_weights()),
        "route": specs.route,
        "keys": specs.keys,
        "xy": obs.xy,
        "vel": obs.vel,
        "radius": obs.radius,
        "on": on,
    }
    pos = specs.start.pose[:, :2]
    need = jnp.float32(ROBOT.radius + ROBOT.safety)
    # the loop's reach at the robot's top speed (the planner's defaults)
    reach = jnp.float32(planner.lookahead + float(ROBOT.v_max) * planner.lookahead_time)
    runs = {k: _scan(f, cmap, args.steps) for k, f in _parts(cfg, need, reach).items()}
    best = best_in_turns({k: (lambda r=run: r(pos, inputs)) for k, run in runs.items()},
                         args.repeats)  # fmt: skip
    base = best["DWA (select_control)"]
    rows = [{"part": k, "ms_per_step": 1e3 * t / args.steps, "of_dwa": t / base}
            for k, t in best.items()]  # fmt: skip
    print(f"B = {b}, {args.steps} steps, best of {args.repeats} rounds "
          f"(reach {float(reach):.2f} m)")  # fmt: skip
    print(f"{'part':34s} {'ms / step':>10s} {'of the DWA':>11s}")
    for r in rows:
        print(f"{r['part']:34s} {r['ms_per_step']:10.3f} {r['of_dwa']:11.3f}")
    out = {
        "batch": b,
        "steps": args.steps,
        "rows": rows,
        **environment(),
    }
    if args.json:
        write_json(args.json, out)


if __name__ == "__main__":
    main()
