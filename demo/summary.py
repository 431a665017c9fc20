"""Paper-style tables from a batch's ``trials.jsonl``: ``summary.md`` and ``summary.png``.

Records of the paper's experiments (their ``experiment`` key: single, multi,
voice) fill the paper's tables beside the paper's figures (docs/design.md); other
records a table per commanded target. Counts, not rates: "9/10" is 9 of the
10 trials of that cell. A trial id recorded twice (a retried error) counts
once, by its last record.

- grasp detection: the record's ``grasp_detection`` stage (the top grasp lies
  on the commanded object; for an absent object: no grasp output);
- execution: the commanded object picked up and held 3 s; handover: it was released
  to the person (a wrong object picked and handed over counts for neither);
- object retrieval (the cascade's records, ``--detector ret-gr``: the paper's "Obj"
  column): its retrieval box is on the commanded object (IoU >= 0.5 with the object's
  visible box, and more than with any other; for an absent object: no box);
- refused: a command naming an object that is not on the table gave no grasp;
- speech exact: the transcript equals the spoken text after normalisation.
"""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from demo.experiments import MULTI_PER_ARRANGEMENT, SINGLE_NAMED, SINGLE_OTHER, TEST_OBJECTS
from demo.record import OUTCOMES

Record = Mapping[str, Any]

# The paper's physical experiments (docs/design.md): means over its objects, counts of 10 / 33.
PAPER_SINGLE = {"grasp detection": 9.86, "execution": 9.25}
PAPER_MULTI = {"grasp detection": 7.88, "execution": 7.50}
PAPER_VOICE = {"speech exact": 19, "grasp detection": 25, "execution": 23}
VOICE_TRIALS = 33
MEASURES = ("grasp detection", "execution", "handover")
RETRIEVAL = "object retrieval"  # the cascade's first stage (Ret-Gr's records only)
ARRANGEMENT_NAMES = {"scatter": "visible", "on_top": "on top", "covered": "covered"}
CHART_NAME = "summary.png"


# ---------------------------------------------------------------- reading
def read_records(path: Path) -> list[dict[str, Any]]:
    """The records of a ``trials.jsonl``, one per trial id (the last one); a line that
    does not parse (a batch killed mid-write) is skipped."""
    by_id: dict[str, dict[str, Any]] = {}
    if not path.is_file():
        return []
    for n, line in enumerate(path.read_text().splitlines()):
        if not line.strip():
            continue
        try:
            record = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(record, dict):
            by_id[str(record.get("trial_id", f"line-{n}"))] = record
    return list(by_id.values())


# ---------------------------------------------------------------- measures
def stage(record: Record, name: str) -> bool:
    return bool((record.get("stages") or {}).get(name))


def measure(record: Record, name: str) -> bool:
    """Whether the trial succeeded at ``name`` (a ``MEASURES`` entry, "refused" or
    "speech exact")."""
    if name == RETRIEVAL:
        return bool(record.get("retrieval_correct"))
    if name == "refused":
        return record.get("outcome") != "error" and not record.get("grasps")
    if name == "speech exact":
        return stage(record, "voice")
    if name in ("execution", "handover"):
        picked = record.get("grasped_object", record.get("target"))
        return stage(record, name) and picked == record.get("target")
    return stage(record, name.replace(" ", "_"))


def count(records: Sequence[Record], name: str) -> tuple[int, int]:
    """(successes, trials) of ``name`` over ``records``."""
    return sum(measure(r, name) for r in records), len(records)


def measures_of(records: Sequence[Record]) -> tuple[str, ...]:
    """``MEASURES``, after the cascade's object retrieval where records have it."""
    if any("retrieval_correct" in r for r in records):
        return (RETRIEVAL, *MEASURES)
    return MEASURES


def cell(records: Sequence[Record], name: str) -> str:
    k, n = count(records, name)
    return f"{k}/{n}" if n else "-"


def mean_per_group(groups: Iterable[Sequence[Record]], name: str, scale: int) -> str:
    """The mean over groups of the successes scaled to ``scale`` trials (the paper's
    "9.86/10": the mean count of 10 trials per object)."""
    rates = [scale * k / n for k, n in (count(g, name) for g in groups) if n]
    return f"{sum(rates) / len(rates):.2f}/{scale}" if rates else "-"


def _group_object(record: Record) -> str:
    return record.get("target") or (record.get("objects") or ["?"])[0]


def by_key(records: Iterable[Record], key: Callable[[Record], str],
           order: Sequence[str] = ()) -> dict[str, list[Record]]:
    """Records grouped by ``key``, groups in ``order`` first, then as they come."""
    groups: dict[str, list[Record]] = {k: [] for k in order}
    for r in records:
        groups.setdefault(key(r), []).append(r)
    return {k: v for k, v in groups.items() if v}


def _paper(value: float | int | None, scale: int | None = None) -> str:
    if value is None:
        return "-"
    text = f"{value:.2f}" if isinstance(value, float) else str(value)
    return f"{text}/{scale}" if scale else text


# ---------------------------------------------------------------- tables
def table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(row) + " |" for row in rows]
    return out


# label, measure, record filter, nominal trials per object, whether the paper reports it
Row = tuple[str, str, Callable[[Record], bool], int, bool]


def per_object_table(records: Sequence[Record], rows: Sequence[Row],
                     paper: Mapping[str, float]) -> list[str]:
    """Objects as columns, then the mean per object and the paper's mean; one ``Row``
    per line."""
    objects = list(by_key(records, _group_object, TEST_OBJECTS))
    header = ["", *objects, "mean", "paper (CGNet)"]
    body = []
    for label, name, keep, scale, reported in rows:
        groups = [[r for r in records if _group_object(r) == o and keep(r)] for o in objects]
        body.append([label, *(cell(g, name) for g in groups), mean_per_group(groups, name, scale),
                     _paper(paper.get(name) if reported else None, scale)])
    return table(header, body)


def _named(r: Record) -> bool:
    return r.get("target") is not None


def _absent(r: Record) -> bool:
    return r.get("target") is None


def _arranged(arrangement: str) -> Callable[[Record], bool]:
    return lambda r: r.get("arrangement") == arrangement


def single_section(records: Sequence[Record]) -> list[str]:
    rows: list[Row] = [(f"{m}, naming it", m, _named, SINGLE_NAMED, True)
                       for m in measures_of(records)]
    rows.append(("refused, naming another object", "refused", _absent, SINGLE_OTHER, False))
    return ["## Single unseen object", "",
            "Each test object alone on the table; 10 commands name it, 5 name another "
            "object (the robot should not move).", "",
            *per_object_table(records, rows, PAPER_SINGLE)]


def multi_section(records: Sequence[Record]) -> list[str]:
    names = measures_of(records)
    rows: list[Row] = [(m, m, _named, 2 * MULTI_PER_ARRANGEMENT, True) for m in names]
    for arrangement in ("on_top", "covered"):
        rows += [(f"{m}, {ARRANGEMENT_NAMES[arrangement]}", m, _arranged(arrangement),
                  MULTI_PER_ARRANGEMENT, False) for m in names[:-1]]
    return ["## Target among 4 distractors", "",
            "Each test object with 4 other objects: 5 trials on top of one, 5 partly "
            "covered by one.", "",
            *per_object_table(records, rows, PAPER_MULTI)]


def voice_section(records: Sequence[Record]) -> list[str]:
    visible = [r for r in records if r.get("arrangement") != "covered"]
    covered = [r for r in records if r.get("arrangement") == "covered"]
    header = ["", f"all (of {len(records)})", f"visible (of {len(visible)})",
              f"covered (of {len(covered)})", "paper (CGNet)"]
    rows = [[name, cell(records, name), cell(visible, name), cell(covered, name),
             _paper(PAPER_VOICE.get(name), VOICE_TRIALS)]
            for name in ("speech exact", *measures_of(records))]
    voices = Counter(str(r.get("voice")) for r in records)
    return ["## Voice handover", "",
            "Spoken commands (TTS voices: " + ", ".join(f"{v} {n}" for v, n in voices.items())
            + "), the target among 4 distractors, in the open or partly covered.", "",
            *table(header, rows)]


def other_section(records: Sequence[Record]) -> list[str]:
    groups = by_key(records, lambda r: r.get("target") or "(absent)")
    names = measures_of(records)
    header = ["target", "trials", *names, "refused", "speech exact"]
    rows = []
    for target, rs in groups.items():
        named = target != "(absent)"
        spoken = [r for r in rs if r.get("transcript") is not None]
        rows.append([target, str(len(rs)), *(cell(rs, m) if named else "-" for m in names),
                     "-" if named else cell(rs, "refused"),
                     cell(spoken, "speech exact") if spoken else "-"])
    return ["## Other trials", "", *table(header, rows)]


SECTIONS: dict[str, Callable[[Sequence[Record]], list[str]]] = {
    "single": single_section, "multi": multi_section, "voice": voice_section}


def outcomes_section(groups: Mapping[str, Sequence[Record]]) -> list[str]:
    header = ["outcome", *groups, "all"]
    every = [r for rs in groups.values() for r in rs]
    rows = []
    for outcome in OUTCOMES:
        counts = [sum(r.get("outcome") == outcome for r in rs) for rs in groups.values()]
        total = sum(r.get("outcome") == outcome for r in every)
        if total:
            rows.append([outcome, *map(str, counts), str(total)])
    return ["## Outcomes", "", *table(header, rows)]


def _mean_wall(records: Sequence[Record]) -> str:
    walls = [float(r["timings"]["trial"]) for r in records
             if isinstance(r.get("timings"), dict) and "trial" in r["timings"]]
    return f"{sum(walls) / len(walls):.1f} s" if walls else "-"


def overview(records: Sequence[Record]) -> list[str]:
    tools = Counter(str(r["tool"]) for r in records if r.get("tool"))
    checkpoints = sorted({str(r["checkpoint"]) for r in records if r.get("checkpoint")})
    engines = Counter(str(r["stt"]) for r in records if r.get("stt"))
    typed = [r for r in records if r.get("transcript") is None]
    spoken = [r for r in records if r.get("transcript") is not None]
    lines = [f"- trials: {len(records)}",
             "- detector: " + (", ".join(f"{t} ({n})" for t, n in tools.items()) or "-")
             + (f"; weights {', '.join(checkpoints)}" if checkpoints else ""),
             f"- mean wall time per trial: {_mean_wall(records)} (typed {_mean_wall(typed)}, "
             f"spoken {_mean_wall(spoken)})"]
    if engines:
        lines.append("- speech recogniser: " + ", ".join(f"{e} ({n})" for e, n in engines.items()))
    return lines


def errors_section(records: Sequence[Record], limit: int = 10) -> list[str]:
    failed = [r for r in records if r.get("outcome") == "error"]
    if not failed:
        return []
    lines = ["## Errors", ""]
    lines += [f"- `{r.get('trial_id', '?')}`: {r.get('error')}" for r in failed[:limit]]
    if len(failed) > limit:
        lines.append(f"- ... and {len(failed) - limit} more")
    return lines


def experiment_groups(records: Iterable[Record]) -> dict[str, list[Record]]:
    """Records by experiment ("other" for none; "bad spec" for lines that never ran)."""
    return by_key(records, lambda r: "bad spec" if r.get("bad_spec")
                  else r.get("experiment") or "other", [*SECTIONS, "other"])


def render(records: Sequence[Record], title: str = "Trials", chart: str | None = None) -> str:
    """The summary's markdown for ``records`` (``chart``: the chart's file name)."""
    groups = experiment_groups(records)
    lines = [f"# {title}", "", *overview(records), ""]
    for name, rs in groups.items():
        if name != "bad spec":
            lines += [*SECTIONS.get(name, other_section)(rs), ""]
    if records:
        lines += [*outcomes_section(groups), ""]
    lines += [*errors_section(records)]
    if chart:
        lines += ["", f"![success per object]({chart})", ""]
    return "\n".join(lines).rstrip() + "\n"


# ---------------------------------------------------------------- detectors side by side
# the paper's robot tables' columns per detector: the cascade's Obj, Grp, Exe, the others'
COMPARE_ORDER = ("ret-gr", "obj-gr", "cgnet", "oracle")
COMPARE_NAMES = {"ret-gr": "Cascade", "obj-gr": "Obj-Gr", "cgnet": "CGNet", "oracle": "oracle"}
SHORT = {RETRIEVAL: "Obj", "grasp detection": "Grp", "execution": "Exe"}


def comparison(batches: Sequence[Sequence[Record]]) -> str:
    """The paper's robot tables with one column group per detector (Cascade: Obj, Grp,
    Exe; Obj-Gr, CGNet, the oracle: Grp, Exe), from batches of the same experiment run
    with different detectors (each batch's records name their ``tool``): per test object
    (per visibility for voice) the commands naming it, and the mean."""
    by_tool: dict[str, list[Record]] = {}
    for records in batches:
        for r in records:
            if r.get("tool") and not r.get("bad_spec"):
                by_tool.setdefault(str(r["tool"]), []).append(r)
    tools = sorted(by_tool, key=lambda t: (COMPARE_ORDER + (t,)).index(t))
    lines = ["# The paper's methods side by side", ""]
    for experiment in (*SECTIONS, "other"):
        per_tool = {t: [r for r in rs if (r.get("experiment") or "other") == experiment
                        and _named(r)] for t, rs in by_tool.items()}
        if not any(per_tool.values()):
            continue
        columns = [(t, m) for t in tools if per_tool[t]
                   for m in (measures_of(per_tool[t])[:-1])]
        header = ["", *(f"{COMPARE_NAMES.get(t, t)} {SHORT[m]}" for t, m in columns)]
        if experiment == "voice":
            groups = {"visible": lambda r: r.get("arrangement") != "covered",
                      "covered": lambda r: r.get("arrangement") == "covered",
                      "all": lambda r: True}
            rows = [[name, *(cell([r for r in per_tool[t] if keep(r)], m) for t, m in columns)]
                    for name, keep in groups.items()]
        else:
            objects = list(by_key((r for rs in per_tool.values() for r in rs),
                                  _group_object, TEST_OBJECTS))
            rows = [[o, *(cell([r for r in per_tool[t] if _group_object(r) == o], m)
                          for t, m in columns)] for o in objects]
            scale = {"single": SINGLE_NAMED, "multi": 2 * MULTI_PER_ARRANGEMENT}.get(
                experiment, 10)
            rows.append(["mean", *(mean_per_group(
                [[r for r in per_tool[t] if _group_object(r) == o] for o in objects], m, scale)
                for t, m in columns)])
        lines += [f"## {TITLES.get(experiment, experiment)}", "", *table(header, rows), ""]
        absent = {t: [r for r in rs if (r.get("experiment") or "other") == experiment
                      and _absent(r)] for t, rs in by_tool.items()}
        if any(absent.values()):
            lines += ["Refused, commands naming an absent object: " + ", ".join(
                f"{COMPARE_NAMES.get(t, t)} {cell(absent[t], 'refused')}"
                for t in tools if absent[t]) + ".", ""]
    return "\n".join(lines).rstrip() + "\n"


# ---------------------------------------------------------------- chart
TITLES = {"single": "single unseen object (commands naming it)",
          "multi": "target among 4 distractors", "voice": "voice handover",
          "other": "other trials"}


def paper_rates(name: str) -> dict[str, float]:
    """The paper's success rates of experiment ``name`` per measure (none for "other")."""
    if name == "voice":
        return {m: v / VOICE_TRIALS for m, v in PAPER_VOICE.items()}
    return {m: v / 10 for m, v in {"single": PAPER_SINGLE, "multi": PAPER_MULTI}.get(
        name, {}).items()}


def chart_panels(groups: Mapping[str, Sequence[Record]]
                 ) -> list[tuple[str, list[str], dict[str, list[float]]]]:
    """(experiment, bar labels, measure -> success rates) per experiment panel."""
    panels = []
    for name, rs in groups.items():
        if name == "bad spec":
            continue
        if name == "voice":
            parts = by_key(rs, lambda r: "covered" if r.get("arrangement") == "covered"
                           else "visible", ["visible", "covered"])
            measures: Sequence[str] = ("speech exact", *measures_of(rs))
        else:
            kept = [r for r in rs if _named(r)] if name == "single" else rs
            parts = by_key(kept, _group_object, TEST_OBJECTS)
            measures = measures_of(rs)
        if not parts:
            continue
        rates = {m: [count(p, m)[0] / len(p) for p in parts.values()] for m in measures}
        panels.append((name, list(parts), rates))
    return panels


def save_chart(path: Path, groups: Mapping[str, Sequence[Record]]) -> bool:
    """A bar chart of success rates per object (per visibility for voice) at ``path``;
    False (nothing written) when there is nothing to plot."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = chart_panels(groups)
    if not panels:
        return False
    fig, axes = plt.subplots(len(panels), 1, figsize=(10, 3.2 * len(panels)), squeeze=False)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, (name, labels, rates) in zip(axes[:, 0], panels, strict=True):
        width = 0.8 / len(rates)
        paper = paper_rates(name)
        for j, (m, values) in enumerate(rates.items()):
            colour = colours[j % len(colours)]
            ax.bar([i + (j - (len(rates) - 1) / 2) * width for i in range(len(labels))],
                   values, width, label=m, color=colour)
            if m in paper:
                ax.axhline(paper[m], color=colour, linestyle="--", linewidth=1,
                           label=f"paper: {m}")
        ax.set_xticks(range(len(labels)), labels, fontsize=8)
        ax.set_xlim(-0.5, max(len(labels), 3) - 0.5)
        ax.set_ylim(0, 1.05)
        ax.set_ylabel("success rate")
        ax.set_title(TITLES.get(name, name))
        ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.0, 0.5))
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return True


def write_summary(out: Path, records_file: str = "trials.jsonl") -> Path:
    """Regenerate ``out/summary.md`` (and ``out/summary.png``) from ``out/trials.jsonl``."""
    records = read_records(out / records_file)
    groups = experiment_groups(records)
    drawn = save_chart(out / CHART_NAME, groups)
    path = out / "summary.md"
    path.write_text(render(records, title=f"Trials: {out.name}",
                           chart=CHART_NAME if drawn else None))
    return path
