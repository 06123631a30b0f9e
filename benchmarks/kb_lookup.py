"""Benchmark: a stop-condition lookup in the embedded Oxigraph store vs rdflib's in-memory store.

The same parameterised SPARQL (``queries.SEGMENT_STOP_CONDITION``, ``?segment`` bound) on
the same quads: the shipped specs plus generated copies of the drawer tasks, about
``--triples`` triples in all. Side by side: through ``KnowledgeBase.query`` on each
backend, and raw (pyoxigraph ``substitutions=`` / rdflib ``initBindings``); also resolving
a whole task (``KnowledgeBase.task``), which the executive does once per run.
Target: the embedded store >= 20x faster than rdflib for the lookup.

    python benchmarks/kb_lookup.py [--triples 4000] [--repeats 200]
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

from rdflib import URIRef

from knowexec.knowledge import queries as Q
from knowexec.knowledge.rdf import task_segment_iri
from knowexec.knowledge.store import SHIPPED_DIR, KnowledgeBase, OxigraphBackend, RdflibMemoryBackend
from knowexec.executive.vocabulary import default_vocabulary

VOCAB = default_vocabulary()


def make_specs(folder: Path, triples: int) -> list[Path]:
    """The shipped specs plus copies of drawer_opening until the store holds ~``triples``."""
    files = sorted(SHIPPED_DIR.rglob("*.yaml"))
    template = (SHIPPED_DIR / "drawer" / "drawer_opening.yaml").read_text()
    probe = KnowledgeBase(OxigraphBackend(None), VOCAB)
    probe.load(files)
    base = _count(probe)
    probe.load([_copy(folder, template, 0)])
    per_copy = max(1, _count(probe) - base)
    probe.close()
    copies = max(0, (triples - base) // per_copy)
    return files + [_copy(folder, template, i) for i in range(copies)]


def _copy(folder: Path, template: str, i: int) -> Path:
    path = folder / f"drawer_copy_{i}.yaml"
    path.write_text(template.replace("task: drawer_opening", f"task: drawer_copy_{i}"))
    return path


def _count(kb: KnowledgeBase) -> int:
    return int(kb.query("SELECT (COUNT(*) AS ?n) WHERE { GRAPH ?g { ?s ?p ?o } }").rows[0][0])


def best_us(fn, repeats: int) -> tuple[float, float]:
    fn()  # warm caches and query parsers
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t0)
    return 1e6 * min(samples), 1e6 * statistics.median(samples)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--triples", type=int, default=4000)
    ap.add_argument("--repeats", type=int, default=200)
    args = ap.parse_args(argv)
    segment = task_segment_iri("drawer_opening", 1.0)
    with tempfile.TemporaryDirectory() as tmp:
        files = make_specs(Path(tmp), args.triples)
        stores = {"Oxigraph (embedded, on disk)": KnowledgeBase(OxigraphBackend(Path(tmp) / "kb"), VOCAB),
                  "Oxigraph (in memory)": KnowledgeBase(OxigraphBackend(None), VOCAB),
                  "rdflib Dataset (in memory)": KnowledgeBase(RdflibMemoryBackend(), VOCAB)}
        for kb in stores.values():
            kb.load(files)
        n = _count(stores["Oxigraph (in memory)"])
        expected = stores["Oxigraph (in memory)"].query(Q.SEGMENT_STOP_CONDITION, {"segment": segment}).rows
        rows = []
        for name, kb in stores.items():
            got = kb.query(Q.SEGMENT_STOP_CONDITION, {"segment": segment}).rows
            assert len(got) == len(expected) == 1, (name, got)
            lookup = best_us(lambda kb=kb: kb.query(Q.SEGMENT_STOP_CONDITION, {"segment": segment}), args.repeats)
            task = best_us(lambda kb=kb: kb.task("drawer_opening"), max(5, args.repeats // 20))
            rows.append((name, lookup, task))
        raw_ox = stores["Oxigraph (in memory)"].backend._store
        import pyoxigraph as ox
        raw_ox_us = best_us(lambda: list(raw_ox.query(Q.SEGMENT_STOP_CONDITION, substitutions={
            ox.Variable("segment"): ox.NamedNode(str(segment))})), args.repeats)
        raw_rdflib = stores["rdflib Dataset (in memory)"].backend
        raw_rdflib_us = best_us(lambda: list(raw_rdflib._ds.query(
            Q.SEGMENT_STOP_CONDITION, initBindings={"segment": URIRef(segment)})), args.repeats) \
            if hasattr(raw_rdflib, "_ds") else None
        for kb in stores.values():
            kb.close()

    print(f"stop-condition lookup (queries.SEGMENT_STOP_CONDITION, ?segment bound), {n} triples, "
          f"{len(files)} spec files; best / median of {args.repeats}")
    print(f"{'store':<30} {'lookup us (best/median)':>24} {'task() ms (best/median)':>24}")
    for name, (lb, lm), (tb, tm) in rows:
        print(f"{name:<30} {lb:11.1f} / {lm:9.1f} {tb / 1e3:11.2f} / {tm / 1e3:9.2f}")
    print(f"{'raw pyoxigraph':<30} {raw_ox_us[0]:11.1f} / {raw_ox_us[1]:9.1f}")
    if raw_rdflib_us:
        print(f"{'raw rdflib Dataset.query':<30} {raw_rdflib_us[0]:11.1f} / {raw_rdflib_us[1]:9.1f}")
    ox_disk, ox_mem, rdf = (r[1][1] for r in rows)
    print()
    print(f"embedded store vs rdflib, lookup (median): {rdf / ox_disk:.0f}x faster (target >= 20x); "
          f"in-memory Oxigraph {rdf / ox_mem:.0f}x")
    print(f"embedded store vs rdflib, task() (median): {rows[2][2][1] / rows[0][2][1]:.1f}x faster")
    return 0


if __name__ == "__main__":
    sys.exit(main())
