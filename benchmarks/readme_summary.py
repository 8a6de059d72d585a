"""The README's results summary, written from the committed result files.

::

    python -m benchmarks.readme_summary            # rewrite the README's section
    python -m benchmarks.readme_summary --check    # exit 1 if the README's section is not what it would write

One small table per family, between the README's markers ``<!-- results-summary:start -->`` and
``<!-- results-summary:end -->``:

- the benchmark suite's Table III comparison: ``benchmarks/results/table3_medium/`` (``aggregate.json`` and the
  run records of its ``runs.tar.xz``, for the seeds and the budget) and its held-out seeds,
  ``table3_medium_heldout/``;
- the Atari learning runs: ``atari/atari_learning.json``;
- the cup handover's agents: ``handover_eval/v1/evaluation.json``, with each agent's ``training.json`` under
  ``handover_rl/`` for its seed and training steps.

Every number in the section is read from those files; the words around them only name what the files hold.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from benchmarks.core.fmt import fmt
from benchmarks.core.paths import RESULTS_DIR
from benchmarks.core.store import glob_runs, run_text

README = Path(__file__).resolve().parent.parent / "README.md"
START = "<!-- results-summary:start -->"
END = "<!-- results-summary:end -->"

SUITE = "table3_medium"
HELDOUT = "table3_medium_heldout"
#: The presets and peers the summary shows, in order, with what each is
SUITE_ROWS = (
    ("a3c", "standard A3C (the paper's baseline)"),
    ("improved-indep", "the paper's improved A3C"),
    ("noisy-gae-async", "the package's recommended preset"),
    ("sb3-a2c", "SB3's A2C, rl-zoo's settings"),
    ("sb3-ppo", "SB3's PPO, rl-zoo's settings"),
)
BASELINE = "a3c"
RECOMMENDED = "noisy-gae-async"
PEERS = ("sb3-a2c", "sb3-ppo")

ATARI = "atari/atari_learning.json"

HANDOVER = "handover_eval/v1/evaluation.json"
HANDOVER_RUNS = "handover_rl"
#: The conditions of the handover's headline rows: the on-cue operator, the default camera
HANDOVER_CELL = {"behaviour": "on_cue", "condition": "right"}
SCRIPTED = "scripted"
#: The reference velocity policy that learns nothing (``benchmarks.handover_eval.ProportionalPolicy``)
REFERENCE = "proportional"
#: The references, each with its row's name
HANDOVER_REFERENCES = ((SCRIPTED, "scripted servo"), (REFERENCE, "proportional reference (no learning)"))
#: The agents of the headline, trained with the packaged YAML blocks: a row's name and its runs (one per seed)
HANDOVER_AGENTS = (
    ("NoisyA3C", ("v1_noisy_a3c_clipped_lin_s0", "v1_noisy_a3c_clipped_lin_s1", "v1_noisy_a3c_clipped_lin_s2")),
    ("NoisyPPO", ("v1_noisy_ppo_s0", "v1_noisy_ppo_s1", "v1_noisy_ppo_s2")),
)


def _json(path: Path) -> Any:
    return json.loads(path.read_text())


def _seeds(seeds: Iterable[int]) -> str:
    """Seeds as ranges: ``100-104``, ``0, 2``."""
    values = sorted(set(seeds))
    parts: list[str] = []
    start = prev = values[0] if values else 0
    for v in [*values[1:], None]:
        if v is not None and v == prev + 1:
            prev = v
            continue
        parts.append(f"{start}-{prev}" if prev > start else f"{start}")
        if v is not None:
            start = prev = v
    return ", ".join(parts) if values else "none"


def _ci(stat: dict[str, Any], spec: str) -> str:
    """A point estimate with its 95 % interval: ``0.510 [0.376, 0.649]``."""
    lo, hi = stat["ci95"]
    return f"{fmt(stat['point'], spec)} [{fmt(lo, spec)}, {fmt(hi, spec)}]"


def _versus(stat: dict[str, Any]) -> str:
    """What a probability of improvement says: ahead, behind, or level (its interval holds 0.5)."""
    lo, hi = stat["ci95"]
    return "ahead" if lo > 0.5 else "behind" if hi < 0.5 else "level (the interval holds 0.5)"


def _against_baseline(versus: dict[str, dict[str, Any]]) -> str:
    """Each shown preset's standing against :data:`BASELINE` by its probability of improvement, where there is one."""
    return "; ".join(
        f"`{preset}` {_versus(versus[key])}" for preset, _ in SUITE_ROWS if (key := f"{preset},{BASELINE}") in versus
    )


def _records(folder: Path) -> list[dict[str, Any]]:
    """The finished runs of a suite campaign: its run records (loose or packed), ``status`` ``"ok"``."""
    paths = [p for p in glob_runs(folder, "runs/**") if p.suffix == ".json" and p.name.startswith("seed")]
    return [r for r in (json.loads(run_text(p)) for p in paths) if r.get("status") == "ok"]


def _steps(n: float) -> str:
    return f"{n / 1e6:g}M"


def suite_section(results: Path) -> list[str]:
    """The Table III comparison on the benchmark suite, on its own seeds and on the held-out ones."""
    suite, held = _json(results / SUITE / "aggregate.json"), _json(results / HELDOUT / "aggregate.json")
    records, held_records = _records(results / SUITE), _records(results / HELDOUT)
    shown = {p for p, _ in SUITE_ROWS}
    groups = {name: group["envs"] for name, group in suite["groups"].items() if name != "all"}
    seeds = {
        name: _seeds(r["seed"] for r in records if r["env_id"] in envs and r["preset"] in shown)
        for name, envs in groups.items()
    }
    budgets = sorted({r["timesteps_budget"] for r in [*records, *held_records]})
    budget = " or ".join(f"{b:,}" for b in budgets)
    envs = suite["groups"]["all"]["envs"]
    lines = [
        "### Table III on the benchmark suite",
        "",
        f"{len(envs)} tasks ({', '.join(envs)}), {budget} env steps per run. The suite's seeds: "
        + "; ".join(f"{seeds[name]} on {name}" for name in groups)
        + f". The recommended preset `{RECOMMENDED}` was chosen on them; the held-out seeds, "
        f"{_seeds(r['seed'] for r in held_records)} on every task, played no part in any choice. Score: the "
        "interquartile mean (IQM) of the final greedy scores, normalised per task from a random policy (0) to the "
        "reward threshold or, where a task has none, to the suite's best run (1), with rliable's 95 % bootstrap "
        f"interval; P(> `{BASELINE}`): the probability that the preset's run beats standard A3C's on a task.",
        "",
        f"| preset | what it is | IQM, suite's seeds | P(> `{BASELINE}`), suite's seeds | IQM, held-out seeds "
        f"| P(> `{BASELINE}`), held-out seeds |",
        "|---|---|---|---|---|---|",
    ]
    for preset, what in SUITE_ROWS:
        cells = [f"`{preset}`", what]
        for data in (suite["groups"]["all"], held["groups"]["all"]):
            stats = data["presets"].get(preset)
            p = data["probability_of_improvement"].get(f"{preset},{BASELINE}")
            cells += [_ci(stats["iqm"], ".3f") if stats else "not run", _ci(p, ".2f") if p else "-"]
        lines.append("| " + " | ".join(cells) + " |")
    return [*lines, "", *_suite_notes(suite, held, records)]


def _suite_notes(suite: dict[str, Any], held: dict[str, Any], records: list[dict[str, Any]]) -> list[str]:
    """What the suite's table says, in words: the budget's reach, the comparisons against A3C and the peers."""
    versus = suite["groups"]["all"]["probability_of_improvement"]
    held_versus = held["groups"]["all"]["probability_of_improvement"]
    with_threshold = sorted({r["env_id"] for r in records if r.get("threshold") is not None})
    no_threshold = sorted({r["env_id"] for r in records} - set(with_threshold))
    reached = {
        env: (
            sum(r.get("steps_to_threshold") is not None for r in records if r["env_id"] == env),
            len([r for r in records if r["env_id"] == env]),
        )
        for env in with_threshold
    }
    learned = [f"{env} ({k} of its {n} runs)" for env, (k, n) in reached.items() if k]
    which = "none" if not learned else ("only " if len(learned) < len(with_threshold) else "") + " and ".join(learned)
    budget = " or ".join(f"{b:,}" for b in sorted({r["timesteps_budget"] for r in records}))
    against, held_against = _against_baseline(versus), _against_baseline(held_versus)
    peers = ", ".join(
        f"P(> `{peer}`) = {_ci(versus[key], '.2f')}" for peer in PEERS if (key := f"{RECOMMENDED},{peer}") in versus
    )
    return [
        f"At {budget} env steps most of these tasks are not learned: of the {len(with_threshold)} with a reward "
        f"threshold, {which} saw a run reach it; the {len(no_threshold)} without one "
        f"({', '.join(no_threshold)}) are scored against the suite's own best run. Against `{BASELINE}` on the "
        f"suite's seeds: {against}; on the held-out seeds: {held_against}. "
        f"`{RECOMMENDED}` against SB3's peers (suite's seeds): {peers}. Per task, every preset and the ablation "
        "ladders: [the suite](docs/benchmarks/suite.md), "
        f"[`{SUITE}/table3.md`](benchmarks/results/{SUITE}/table3.md), "
        f"[`{HELDOUT}/table3.md`](benchmarks/results/{HELDOUT}/table3.md).",
    ]


def atari_section(results: Path) -> list[str]:
    """The Atari learning runs: the mean score of the last 100 games at the steps each run reached."""
    table = _json(results / ATARI)
    lines = [
        "### Atari: " + ", ".join(sorted({key.split("/", 1)[0].removesuffix("NoFrameskip-v4") for key in table})),
        "",
        "Mean true game score of the last 100 games at the agent steps each run has reached: the median over seeds, "
        "each seed's in brackets.",
        "",
        "| game | candidate | seeds (agent steps reached) | last-100 mean score |",
        "|---|---|---|---|",
    ]
    steps: list[int] = []
    stopped = 0
    for key, row in table.items():
        game, candidate = key.split("/", 1)
        seeds = sorted(row["seeds"], key=int)
        steps += [row["seeds"][s] for s in seeds]
        stopped += sum(1 for s in seeds if row["reached"].get(s))
        reached = ", ".join(f"{s} ({_steps(row['seeds'][s])})" for s in seeds)
        latest = row["latest"]
        values = ", ".join(fmt(v, ".1f") for v in latest["seeds"])
        lines.append(f"| {game} | `{candidate}` | {reached} | {fmt(latest['median'], '.2f')} [{values}] |")
    partial = sorted({s for s in steps if s < max(steps)})
    lines += [
        "",
        f"The runs so far reached {_steps(max(steps))} agent steps"
        + (f", some only {' or '.join(_steps(s) for s in partial)} (partial)" if partial else "")
        + f"; {stopped or 'none'} reached its stop score, so these are scores early in training. "
        "Details: [Atari learning runs](docs/benchmarks/atari.md), "
        "[`atari/atari_learning.md`](benchmarks/results/atari/atari_learning.md).",
    ]
    return lines


def _handover_cells(evaluation: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """The evaluation's headline cells by controller (a run's folder name, or ``scripted`` / ``proportional``)."""
    cells = {}
    for cell in evaluation["cells"]:
        if all(cell[k] == v for k, v in HANDOVER_CELL.items()):
            cells[Path(cell["controller"]).name] = cell
    return cells


def _per_seed(values: Sequence[float], spec: str, unit: str = "") -> str:
    return " / ".join(fmt(v, spec) for v in values) + unit


def handover_section(results: Path) -> list[str]:
    """The cup handover on CupHandover-v1: the agents' seeds, against the scripted servo and a rule that learns nothing."""
    evaluation = _json(results / HANDOVER)
    cells = _handover_cells(evaluation)
    scripted = cells[SCRIPTED]["metrics"]["time_to_grasp_mean_s"]
    first = cells[SCRIPTED]
    lines = [
        f"### The cup handover, `{evaluation['env_id']}`",
        "",
        f"Every controller on the same {first['metrics']['episodes']} evaluation episodes (seeds "
        f"{_seeds(range(first['seeds'][0], first['seeds'][1] + 1))}, never used in training) with the on-cue operator "
        "and the default camera; one value per training seed where a row has several.",
        "",
        "| controller | trained | success | time to grasp, mean (s) | x the scripted servo's | peak force, max (N) |",
        "|---|---|---|---|---|---|",
    ]
    for controller, name in HANDOVER_REFERENCES:
        lines.append(_handover_row(name, "-", [cells[controller]["metrics"]], scripted))
    agents: list[dict[str, Any]] = []
    for name, runs in HANDOVER_AGENTS:
        trained = [_json(results / HANDOVER_RUNS / run / "training.json") for run in runs]
        metrics = [cells[run]["metrics"] for run in runs]
        agents += metrics
        steps = [f"{t['timesteps']:,}" for t in trained]
        budget = f"{steps[0]} env steps each" if len(set(steps)) == 1 else " / ".join(steps) + " env steps"
        seeds = ", ".join(str(t["seed"]) for t in trained)
        lines.append(_handover_row(f"{name} (packaged block)", f"seeds {seeds}; {budget}", metrics, scripted))
    return [*lines, "", *_handover_notes(cells[REFERENCE]["metrics"], agents)]


def _handover_row(name: str, trained: str, metrics: list[dict[str, Any]], scripted: float) -> str:
    success = _per_seed([m["success_rate"] * 100 for m in metrics], ".0f", " %")
    times = [m["time_to_grasp_mean_s"] for m in metrics]
    ratio = _per_seed([t / scripted for t in times], ".2f")
    force = _per_seed([m["peak_force_max_n"] for m in metrics], ".1f")
    return f"| {name} | {trained} | {success} | {_per_seed(times, '.2f')} | {ratio} | {force} |"


def _handover_notes(reference: dict[str, Any], agents: list[dict[str, Any]]) -> list[str]:
    """Whether the rule that learns nothing does as well as the agents, from the numbers above."""
    success = [m["success_rate"] * 100 for m in agents]
    times = [m["time_to_grasp_mean_s"] for m in agents]
    ref_success, ref_time = reference["success_rate"] * 100, reference["time_to_grasp_mean_s"]
    matches = ref_success >= min(success) and ref_time <= max(times)
    return [
        f"The proportional reference, a fixed rule that steers at the perceived cup and learns nothing, "
        f"{'matches' if matches else 'does not match'} the agents ({fmt(ref_success, '.0f')} % at "
        f"{fmt(ref_time, '.2f')} s, the agents {fmt(min(success), '.0f')}-{fmt(max(success), '.0f')} % at "
        f"{fmt(min(times), '.2f')}-{fmt(max(times), '.2f')} s). The other operators, cameras and cups: [Handover: agents]"
        "(docs/benchmarks/handover_rl.md), [`handover_eval/v1/evaluation.md`]"
        "(benchmarks/results/handover_eval/v1/evaluation.md).",
    ]


def summary(results: Path = RESULTS_DIR) -> str:
    """
    The README's section, markers included.

    :param results: The results folder to read (``benchmarks/results``)
    """
    lines = [
        START,
        "<!-- written by `python -m benchmarks.readme_summary` from the committed result files: do not edit -->",
        "",
        "## Results",
        "",
        "A summary of the committed results, generated from them; each family's page and report have the rest.",
        "",
        *suite_section(results),
        "",
        *atari_section(results),
        "",
        *handover_section(results),
        END,
    ]
    return "\n".join(lines)


def replace_section(text: str, section: str) -> str:
    """
    ``text`` with its part from :data:`START` to :data:`END` replaced by ``section``.

    :param text: The README
    :param section: The new section, markers included
    :raise ValueError: The README lacks a marker, or has them in the wrong order
    """
    start, end = text.find(START), text.find(END)
    if start < 0 or end < start:
        raise ValueError(f"README.md needs the markers {START} and {END}, in that order, around its results summary")
    return text[:start] + section + text[end + len(END) :]


def check(readme: Path = README, results: Path = RESULTS_DIR) -> str | None:
    """
    Why the README's section is not what :func:`summary` writes, or ``None`` when it is.

    :param readme: The README
    :param results: The results folder
    """
    text = readme.read_text()
    try:
        expected = replace_section(text, summary(results))
    except ValueError as err:
        return str(err)
    if expected != text:
        return f"{readme.name}'s results summary is stale: run `python -m benchmarks.readme_summary` and commit the result"
    return None


def main(argv: Sequence[str] | None = None) -> int:
    """
    Write the README's section, or with ``--check`` say whether it is current.

    :param argv: The command line's arguments (default: ``sys.argv[1:]``)
    :return: The exit status: 1 when ``--check`` finds the section stale or the README lacks its markers
    """
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--check", action="store_true", help="change nothing; exit 1 if the README's section is stale")
    parser.add_argument("--readme", type=Path, default=README, help="the README to write (default: the checkout's)")
    parser.add_argument("--results", type=Path, default=RESULTS_DIR, help="the results folder to read")
    args = parser.parse_args(argv)
    if args.check:
        problem = check(args.readme, args.results)
        if problem:
            print(problem, file=sys.stderr)
            return 1
        print(f"{args.readme.name}'s results summary is current")
        return 0
    text = args.readme.read_text()
    try:
        args.readme.write_text(replace_section(text, summary(args.results)))
    except ValueError as err:
        print(err, file=sys.stderr)
        return 1
    print(f"wrote the results summary of {args.readme}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
