"""Benchmark: environment steps per second, ours against POGEMA, through the PettingZoo parallel API.

What it measures: how many ``step`` calls per second each environment takes
with uniformly random actions on ``kiva-33x46.map`` (the RHCR / POGEMA
warehouse), with 32 and 192 robots.

Protocol, the same for every environment:

- map: ``../shared/maps/kiva-33x46.map`` (33 x 46; ``@`` shelves are the only
  obstacles, ``.``, ``e`` and ``r`` cells are free);
- ours: ``fleet.envs.warehouse_v0.parallel_env(map=..., n_robots=n, tasks="endpoints",
  starts="random", shelves="block", max_cycles=10**9)`` (lifelong: a robot that
  reaches its pick endpoint gets another; random distinct start cells; a move
  into a shelf leaves the robot in place);
- POGEMA 1.4.0: ``GridConfig(map=..., num_agents=n, obs_radius=5, seed=s,
  max_episode_steps=10**6, on_target="restart")`` (lifelong too; the kiva text
  is turned into POGEMA's map string, ``#`` for ``@`` and ``.`` for every
  other cell, so starts and goals are random free cells), measured twice: its
  native API (``pogema_v0(grid_config=...)``, ``step(list_of_actions)``) and its
  PettingZoo parallel wrapper (``integration="PettingZoo"``,
  ``step(dict_of_actions)``);
- seeds 0..4: ``reset(seed=s)`` (POGEMA: ``seed=s`` in the ``GridConfig``),
  not timed; then the timed loop of N steps (3000 at 32 robots, 1500 at 192),
  each drawing its actions with one
  ``np.random.default_rng(s).integers(0, 5, len(agents)).tolist()`` call (the
  generator made once per seed) and passing them to ``step``; the drawing is
  inside the timing. Figures are the median steps/s over the seeds (min..max).

The observations are of comparable size: ours gives each robot a
``(4, 11, 11)`` uint8 window (shelves, other robots, stations, goal) plus its
cell and its goal; POGEMA's default observation is ``(3, 11, 11)`` float32
(obstacles, agents, target) with ``obs_radius=5``.

Targets, ours through the PettingZoo parallel API: >= 3700 steps/s at 32
robots and >= 1000 at 192. The table also shows POGEMA's published figures
(3726 and 674 steps/s native at 32 and 192 robots, 390 through PettingZoo at
192; other hardware, so read them beside this run's POGEMA columns) and the
ratios ours / POGEMA from this run. A missed target is printed as MISSED
with its figure; the script still exits 0.

POGEMA runs in its own virtual environment (its pins, e.g. pydantic 1 and
gymnasium 0.28, should not touch the project's): ``$POGEMA_VENV``, by default
``~/.cache/fleet/pogema-venv`` (under ``$XDG_CACHE_HOME`` where set). If that venv's python cannot import pogema 1.4.0,
the script makes it (``python -m venv DIR``, then ``DIR/bin/pip install
pogema==1.4.0``, which needs PyPI); if that fails it prints ``POGEMA: not
available (reason)`` and reports ours beside the published figures only. The
POGEMA measurement is a small script run in that venv by ``subprocess``,
after ours, so the two never share the CPU; it prints JSON for this script.
``bench/peers/build_pogema.sh VENV`` makes such a venv ahead, anywhere
(then ``export POGEMA_VENV=VENV``).

Needs: numpy and the project (``envs``); ``../shared/maps/`` beside the
repository (without it the script says so and exits 0).

Run from the repository root::

    python bench/env.py                    # full run (about a minute, plus the venv the first time)
    python bench/env.py --steps-scale 0.1  # a smoke run, a tenth of the steps
    python bench/env.py --json             # every figure as one JSON object
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

# bench/ is on sys.path when a script in it runs
from _report import add_markdown, finish, print_columns, print_verdicts

from fleet.envs.warehouse_v0 import parallel_env

MAPS_DIR = Path(__file__).resolve().parents[1].parent / "shared" / "maps"
MAP_NAME = "kiva-33x46.map"
ROBOTS = (32, 192)
STEPS = {32: 3000, 192: 1500}  # timed steps per seed
SEEDS = tuple(range(5))
TARGETS = {32: 3700.0, 192: 1000.0}  # steps/s, ours through the PettingZoo parallel API
PUBLISHED = {  # POGEMA's published steps/s on this map (other hardware)
    32: {"native": 3726.0, "pettingzoo": None},
    192: {"native": 674.0, "pettingzoo": 390.0},
}
POGEMA_VERSION = "1.4.0"
#: where the script makes POGEMA's virtual environment unless $POGEMA_VENV names one: the user's cache
DEFAULT_VENV = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "fleet" / "pogema-venv"
N_ACTIONS = 5  # both envs: ours 0 up, 1 right, 2 down, 3 left, 4 wait; POGEMA 0 wait and 4 moves
OBSTACLE = "@"  # the only obstacle letter in kiva-33x46

# Run inside the POGEMA venv. Reads {"map", "robots", "steps", "seeds"} as JSON on stdin,
# prints one JSON object on stdout. Kept to the standard library, numpy and pogema.
_POGEMA_SCRIPT = r'''
import json
import sys
import time

import numpy as np
import pogema
from pogema import GridConfig, pogema_v0

N_ACTIONS = 5


def config(cfg, n, seed, **extra):
    return GridConfig(map=cfg["map"], num_agents=n, obs_radius=5, seed=seed,
                      max_episode_steps=10**6, on_target="restart", **extra)


def native(cfg, n, steps, seed):
    env = pogema_v0(grid_config=config(cfg, n, seed))
    obs, _ = env.reset()
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    for _ in range(steps):
        env.step(rng.integers(0, N_ACTIONS, n).tolist())
    dt = time.perf_counter() - t0
    return steps / dt, list(np.asarray(obs[0]).shape), str(np.asarray(obs[0]).dtype)


def pettingzoo(cfg, n, steps, seed):
    env = pogema_v0(grid_config=config(cfg, n, seed, integration="PettingZoo"))
    obs, _ = env.reset(seed=seed)
    if len(env.agents) != n:
        raise RuntimeError(f"{len(env.agents)} agents after reset, expected {n}")
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    for _ in range(steps):
        actions = rng.integers(0, N_ACTIONS, len(env.agents)).tolist()
        env.step(dict(zip(env.agents, actions)))
    dt = time.perf_counter() - t0
    if len(env.agents) != n:
        raise RuntimeError(f"{len(env.agents)} agents left after {steps} steps, expected {n}")
    first = next(iter(obs.values()))
    return steps / dt, list(first.shape), str(first.dtype), type(env).__name__


def main():
    cfg = json.load(sys.stdin)
    versions = {"pogema": pogema.__version__, "python": sys.version.split()[0]}
    for name in ("numpy", "gymnasium", "pydantic", "pettingzoo"):
        try:
            versions[name] = __import__(name).__version__
        except Exception:
            versions[name] = None
    out = {"versions": versions, "native": {}, "pettingzoo": {}, "pettingzoo_error": None}
    for n in cfg["robots"]:
        steps = cfg["steps"][str(n)]
        runs = [native(cfg, n, steps, s) for s in cfg["seeds"]]
        out["native"][str(n)] = [r[0] for r in runs]
        out["obs_shape"], out["obs_dtype"] = runs[0][1], runs[0][2]
    try:
        for n in cfg["robots"]:
            steps = cfg["steps"][str(n)]
            runs = [pettingzoo(cfg, n, steps, s) for s in cfg["seeds"]]
            out["pettingzoo"][str(n)] = [r[0] for r in runs]
            out["pettingzoo_obs_shape"], out["pettingzoo_obs_dtype"] = runs[0][1], runs[0][2]
            out["pettingzoo_class"] = runs[0][3]
    except Exception as exc:
        out["pettingzoo"] = {}
        out["pettingzoo_error"] = f"{type(exc).__name__}: {exc}"
    json.dump(out, sys.stdout)


main()
'''


class PogemaUnavailable(Exception):
    """POGEMA's venv could not be made, or its measurement did not run."""


def med(xs: list[float]) -> dict[str, float]:
    return {"median": statistics.median(xs), "min": min(xs), "max": max(xs)}


def log(msg: str) -> None:
    """Progress on stderr, so that ``--json`` output stays one object."""
    print(msg, file=sys.stderr, flush=True)


# -------------------------------------------------------------------- ours
def measure_ours(path: Path, n: int, steps: int, seed: int) -> float:
    """Steps/s of our env through the PettingZoo parallel API (reset not timed)."""
    env = parallel_env(
        map=str(path), n_robots=n, tasks="endpoints", starts="random", shelves="block", max_cycles=10**9
    )
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    for _ in range(steps):
        actions = rng.integers(0, N_ACTIONS, len(env.agents)).tolist()
        env.step(dict(zip(env.agents, actions, strict=True)))
    dt = time.perf_counter() - t0
    if len(env.agents) != n:
        raise RuntimeError(f"ours: {len(env.agents)} robots left after {steps} steps, expected {n}")
    return steps / dt


# ------------------------------------------------------------------ POGEMA
def pogema_map(text: str) -> str:
    """POGEMA's map string for MovingAI ``.map`` text: ``#`` obstacle, ``.`` free."""
    lines = text.splitlines()
    rows = lines[lines.index("map") + 1 :] if "map" in lines else lines
    return "\n".join("".join("#" if ch == OBSTACLE else "." for ch in row.rstrip("\r")) for row in rows if row.strip())


def _venv_python(venv: Path) -> Path:
    return venv / ("Scripts/python.exe" if os.name == "nt" else "bin/python")


def _pogema_version(python: Path) -> str | None:
    if not python.exists():
        return None
    probe = subprocess.run(
        [str(python), "-c", "import pogema; print(pogema.__version__)"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    return probe.stdout.strip() if probe.returncode == 0 else None


def _tail(text: str, lines: int = 3) -> str:
    return " | ".join(line.strip() for line in text.strip().splitlines()[-lines:]) or "no output"


def ensure_pogema(venv: Path) -> tuple[Path, str]:
    """The venv's python and what was done to get it; ``PogemaUnavailable`` when it cannot be made."""
    python = _venv_python(venv)
    found = _pogema_version(python)
    if found == POGEMA_VERSION:
        return python, f"found pogema {found} in {venv}"
    existed = python.exists()
    try:
        if not existed:
            log(f"POGEMA: creating a venv at {venv} ...")
            made = subprocess.run(
                [sys.executable, "-m", "venv", str(venv)], capture_output=True, text=True, timeout=300
            )
            if made.returncode != 0:
                raise PogemaUnavailable(f"python -m venv {venv} failed: {_tail(made.stderr + made.stdout)}")
        log(f"POGEMA: pip install pogema=={POGEMA_VERSION} into {venv} ...")
        pip = subprocess.run(
            [str(python), "-m", "pip", "install", "--disable-pip-version-check", "-q", f"pogema=={POGEMA_VERSION}"],
            capture_output=True,
            text=True,
            timeout=600,
        )
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise PogemaUnavailable(f"setting up {venv}: {exc}") from None
    if pip.returncode != 0:
        raise PogemaUnavailable(f"pip install pogema=={POGEMA_VERSION} failed: {_tail(pip.stderr + pip.stdout)}")
    found = _pogema_version(python)
    if found != POGEMA_VERSION:
        raise PogemaUnavailable(f"after pip install, {python} imports pogema {found!r}, not {POGEMA_VERSION}")
    if existed:
        return python, f"installed pogema {found} into the existing {venv}"
    return python, f"created {venv} with pogema {found}"


def measure_pogema(python: Path, map_text: str, steps: dict[int, int]) -> dict[str, Any]:
    """Run ``_POGEMA_SCRIPT`` in the venv and parse its JSON."""
    cfg = {"map": map_text, "robots": list(ROBOTS), "steps": {str(n): s for n, s in steps.items()}, "seeds": SEEDS}
    with tempfile.TemporaryDirectory(prefix="fleet-bench-pogema-") as tmp:
        script = Path(tmp) / "measure_pogema.py"
        script.write_text(_POGEMA_SCRIPT, encoding="utf-8")
        try:
            run = subprocess.run(
                [str(python), str(script)],
                input=json.dumps(cfg),
                capture_output=True,
                text=True,
                cwd=tmp,
                timeout=900,
            )
        except subprocess.TimeoutExpired:
            raise PogemaUnavailable("the measurement script took over 900 s") from None
    if run.returncode != 0:
        raise PogemaUnavailable(f"the measurement script failed: {_tail(run.stderr, 2)}")
    try:
        return json.loads(run.stdout)
    except json.JSONDecodeError:
        raise PogemaUnavailable(f"the measurement script printed no JSON: {_tail(run.stdout, 2)}") from None


# ------------------------------------------------------------------ report
def targets(res: dict[str, Any]) -> list[tuple[str, bool, str]]:
    """(name, met, figure) for every target."""
    out = []
    for n in ROBOTS:
        sps = res["ours"][str(n)]["steps_per_s"]["median"]
        out.append((f"{n} robots: >= {TARGETS[n]:g} steps/s", sps >= TARGETS[n], f"{sps:.0f} steps/s"))
    return out


def _f(x: dict[str, float] | None) -> str:
    if x is None:
        return "-"
    return f"{x['median']:.0f} ({x['min']:.0f}..{x['max']:.0f})"


def _ratio(ours: float, theirs: dict[str, float] | None) -> str:
    return f"{ours / theirs['median']:.2f}x" if theirs else "-"


def print_table(res: dict[str, Any]) -> None:
    p = res["pogema"]
    head = (
        "robots",
        "ours (PettingZoo parallel API)",
        "POGEMA native (this run)",
        "POGEMA PettingZoo (this run)",
        "POGEMA published",
        "target (ours)",
    )
    rows = []
    for n in ROBOTS:
        key = str(n)
        pub = PUBLISHED[n]
        published = f"{pub['native']:.0f} native" + (f", {pub['pettingzoo']:.0f} PZ" if pub["pettingzoo"] else "")
        rows.append(
            (
                f"{n}",
                _f(res["ours"][key]["steps_per_s"]),
                _f(p["native"].get(key)),
                _f(p["pettingzoo"].get(key)),
                published,
                f">= {TARGETS[n]:g}",
            )
        )
    print(f"env steps/s on {MAP_NAME}, uniformly random actions, median (min..max) over seeds {SEEDS[0]}..{SEEDS[-1]}")
    steps = ", ".join(f"{res['steps'][str(n)]} at {n} robots" for n in ROBOTS)
    print(f"timed steps per seed: {steps}; reset not timed, action drawing timed\n")
    print_columns(head, rows)

    print("\nratios from this run (medians)")
    for n in ROBOTS:
        key = str(n)
        ours = res["ours"][key]["steps_per_s"]["median"]
        pz, nat = p["pettingzoo"].get(key), p["native"].get(key)
        pub = PUBLISHED[n]
        print(
            f"  {n:>3} robots: ours / POGEMA PettingZoo {_ratio(ours, pz):>7}"
            f"   ours / POGEMA native {_ratio(ours, nat):>7}"
            f"   (ours / published native {ours / pub['native']:.2f}x)"
        )

    print()
    if p["available"]:
        v = p["versions"]
        print(
            f"POGEMA: {p['setup']}; pogema {v['pogema']}, python {v['python']}, numpy {v['numpy']}, "
            f"gymnasium {v['gymnasium']}, pydantic {v['pydantic']}"
        )
        if p["pettingzoo_error"]:
            print(f"POGEMA PettingZoo integration: failed ({p['pettingzoo_error']}); native figures kept")
        else:
            print(
                f"POGEMA PettingZoo integration: GridConfig(integration='PettingZoo') -> {p.get('pettingzoo_class')} "
                f"(pettingzoo package in its venv: {v['pettingzoo'] or 'not installed, not needed'})"
            )
        print(
            f"observations per robot: ours window (4, 11, 11) uint8 + cell + goal; "
            f"POGEMA {tuple(p['obs_shape'])} {p['obs_dtype']}"
            + (f" (PettingZoo wrapper: {p['pettingzoo_obs_dtype']} copy)" if p.get("pettingzoo_obs_dtype") else "")
        )
    else:
        print(f"POGEMA: not available ({p['reason']}); published figures only")
    print()
    print_verdicts(targets(res))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--steps-scale", type=float, default=1.0, help="multiply the timed steps (e.g. 0.1 for a smoke run)"
    )
    ap.add_argument("--json", action="store_true", help="print every figure as one JSON object")
    add_markdown(ap)
    args = ap.parse_args(argv)
    if not args.steps_scale > 0:
        ap.error("--steps-scale must be positive")
    path = MAPS_DIR / MAP_NAME
    if not path.is_file():
        print(f"bench/env.py needs {path} (the ../shared/maps/ folder beside the repository); it is absent, skipping")
        return 0
    steps = {n: max(1, round(STEPS[n] * args.steps_scale)) for n in ROBOTS}
    res: dict[str, Any] = {
        "map": MAP_NAME,
        "seeds": list(SEEDS),
        "steps": {str(n): s for n, s in steps.items()},
        "steps_scale": args.steps_scale,
        "ours": {},
        "published": {str(n): v for n, v in PUBLISHED.items()},
    }
    for n in ROBOTS:
        log(f"ours: {n} robots, {steps[n]} steps x {len(SEEDS)} seeds ...")
        sps = [measure_ours(path, n, steps[n], s) for s in SEEDS]
        res["ours"][str(n)] = {"steps_per_s": med(sps), "per_seed": sps}

    venv = Path(os.environ.get("POGEMA_VENV") or DEFAULT_VENV)
    pog: dict[str, Any] = {"venv": str(venv), "native": {}, "pettingzoo": {}}
    try:
        python, setup = ensure_pogema(venv)
        log(f"POGEMA: {setup}; measuring ...")
        raw = measure_pogema(python, pogema_map(path.read_text(encoding="utf-8")), steps)
    except PogemaUnavailable as exc:
        pog.update(available=False, reason=str(exc))
    else:
        pog.update(
            available=True,
            setup=setup,
            versions=raw["versions"],
            obs_shape=raw["obs_shape"],
            obs_dtype=raw["obs_dtype"],
            pettingzoo_error=raw["pettingzoo_error"],
            pettingzoo_class=raw.get("pettingzoo_class"),
            pettingzoo_obs_dtype=raw.get("pettingzoo_obs_dtype"),
        )
        for api in ("native", "pettingzoo"):
            for key, sps in raw[api].items():
                pog[api][key] = med(sps)
                pog[api][key]["per_seed"] = sps
    res["pogema"] = pog
    res["ratios"] = {
        str(n): {
            f"ours_over_pogema_{api}": (
                res["ours"][str(n)]["steps_per_s"]["median"] / pog[api][str(n)]["median"]
                if str(n) in pog[api]
                else None
            )
            for api in ("pettingzoo", "native")
        }
        for n in ROBOTS
    }
    return finish(res, targets(res), print_table, args.json, args.markdown)


if __name__ == "__main__":
    sys.exit(main())
