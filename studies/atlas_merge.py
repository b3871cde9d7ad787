"""Merge atlas runs of separate crease counts into one atlas (``python -m studies.atlas_merge OUT RUN...``).

A full atlas on a loaded machine is run as one ``dersim atlas --creases N`` process per crease count,
so that each finished count is kept. This reads each RUN/atlas.json (and RUN/states.json, the
thumbnails of the stable states), checks that the runs share every setting but the crease counts,
and writes OUT/atlas.json (``creases`` merged, ``wall_s`` per run under ``runs``), OUT/states.json,
OUT/atlas.png (Fig. 4 style) and OUT/states.png (Fig. 3 style), drawn by ``studies.atlas_cli``, and
OUT/table.md, the per-n_c table of docs/atlas.md (``table``).
"""

from __future__ import annotations

import json
import sys
from dataclasses import fields
from pathlib import Path

from studies.atlas import AtlasConfig
from studies.atlas_cli import draw_atlas, draw_states

SHARED = ("angle_deg", "lo", "hi", "seeds", "samples", "quick", "max_steps", "switch_depth", "dynamics")
"""The settings the merged runs must agree on."""
PHASES = ("discovery", "continuation", "switching", "samples")


def special_points(r: dict) -> list[dict]:
    """The special points of one crease count's atlas by O_c, each once, with the branches it was found
    on (``branches``): a closed branch that both halves of its continuation went round, and switched
    branches that run back over computed ones, find the same point again (equal type and O_c to
    10⁻³, equal ε to 10⁻² relative). A located copy is preferred to a bracketed one."""
    out: list[dict] = []
    for s in sorted(r["special_points"], key=lambda s: (not s.get("located", True), s["value"])):
        same = [o for o in out if o["type"] == s["type"] and abs(o["value"] - s["value"]) < 1e-3
                and abs(o["energy"] - s["energy"]) <= 1e-2 * abs(o["energy"])]
        if same:
            if s["branch"] not in same[0]["branches"]:
                same[0]["branches"].append(s["branch"])
        else:
            out.append(s | {"branches": [s["branch"]]})
    return sorted(out, key=lambda s: s["value"])


def table(doc: dict) -> str:
    """The markdown table of docs/atlas.md: per n_c the branches, the special points (type, O_c, ε,
    multiplicity where > 1, "not located" where the located point is only bracketed, the branches), the
    stable states at each sample value (label, ε; † where the dynamics decided), the wall time (total,
    then discovery / continuation / switching / samples) and, for runs that record it, the CPU time
    alike."""
    samples = [str(v) for v in doc["config"]["samples"]]
    head = ["n_c", "branches", "special points (type O_c, ε; branch)"] + [f"O_c = {v}" for v in samples] + \
        ["wall (discovery / continuation / switching / samples), s; CPU where recorded"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for n in sorted(doc["creases"], key=int):
        r = doc["creases"][n]
        if "error" in r:
            lines.append(f"| {n} | — | failed: {r['error'][:120]} |" + " |" * (len(head) - 3))
            continue
        sp = "; ".join(f"{s['type']} {s['value']:.5g} (ε {s['energy']:.4g}"
                       f"{', ×' + str(s['multiplicity']) if s.get('multiplicity', 1) > 1 else ''}"
                       f"{'' if s.get('located', True) else ', not located'}; {', '.join(s['branches'])})"
                       for s in special_points(r)) or "—"
        states = [", ".join(f"{e['label']} {e['energy']:.4g}{'' if e['decided_by'] == 'agree' else ' †'}"
                            for e in r["stable_states"].get(v, [])) or "—" for v in samples]
        t, c = r["timing"], r.get("cpu_timing")
        cpu = (f"; CPU {sum(c.values()):.0f} ({' / '.join(f'{c[k]:.0f}' for k in PHASES)})" if c else "")
        lines.append(f"| {n} | {len(r['branches'])} | {sp} | " + " | ".join(states) +
                     f" | {r['wall_s']:.0f} ({' / '.join(f'{t[k]:.0f}' for k in PHASES)}){cpu} |")
    return "\n".join(lines) + "\n"


def merge(out: Path, runs: list[Path]) -> dict:
    """Merge the atlas runs under ``runs`` into ``out`` (see the module docstring); returns atlas.json."""
    docs = [json.loads((r / "atlas.json").read_text()) for r in runs]
    base = docs[0]["config"]
    for r, d in zip(runs, docs):
        bad = [k for k in SHARED if d["config"].get(k) != base.get(k)]
        if bad:
            raise ValueError(f"{r}: settings {bad} differ from those of {runs[0]}: runs of one atlas must share "
                             f"every setting but the crease counts")
    creases: dict[str, dict] = {}
    thumbs: dict[str, dict] = {}
    for r, d in zip(runs, docs):
        creases.update(d["creases"])
        path = r / "states.json"
        if path.exists():
            thumbs.update(json.loads(path.read_text()))
    names = {f.name for f in fields(AtlasConfig)}
    cfg = AtlasConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in base.items() if k in names}
                      | {"creases": tuple(sorted(int(n) for n in creases))})
    doc = {"config": base | {"creases": list(cfg.creases)}, "executor": "separate runs",
           "runs": [{"dir": str(r), "creases": d["config"]["creases"], "finished": d["finished"],
                     "wall_s": d["wall_s"]} for r, d in zip(runs, docs)],
           "finished": sorted(int(n) for n in creases), "creases": creases}
    out.mkdir(parents=True, exist_ok=True)
    (out / "atlas.json").write_text(json.dumps(doc, indent=1))
    (out / "states.json").write_text(json.dumps(thumbs))
    (out / "table.md").write_text(table(doc))
    results = {int(n): creases[n] | {"thumbnails": thumbs.get(n, {})} for n in creases}
    draw_atlas(out / "atlas.png", results, cfg)
    draw_states(out / "states.png", results, cfg)
    return doc


def main(argv: list[str]) -> int:
    if len(argv) < 2:
        print("usage: python -m studies.atlas_merge OUT RUN_DIR [RUN_DIR ...]", file=sys.stderr)
        return 2
    runs = [Path(a) for a in argv[1:]]
    missing = [str(r) for r in runs if not (r / "atlas.json").exists()]
    if missing:
        print(f"atlas_merge: RUN_DIR {missing}: no atlas.json there (a run writes it after its first crease count)",
              file=sys.stderr)
        return 2
    try:
        doc = merge(Path(argv[0]), runs)
    except ValueError as err:
        print(f"atlas_merge: {err}", file=sys.stderr)
        return 2
    print(f"atlas_merge: n_c = {doc['finished']} → {Path(argv[0]) / 'atlas.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
