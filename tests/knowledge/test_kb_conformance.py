"""Conformance: the real PR2 pancake-flipping specs (RoboHow) load unchanged, their GMMs parse."""
from __future__ import annotations

import pytest

from kb_helpers import PANCAKE
from knowexec.knowledge.gmm import read_lasa_gmm
from knowexec.knowledge.dump import dump_spec_yaml
from knowexec.knowledge.loader import load_spec_file
from knowexec.knowledge.rdf import file_graph_iri, graph_to_specs, specs_to_graph
from knowexec.knowledge.store import KnowledgeBase
from knowexec.executive.vocabulary import default_vocabulary

VOCAB = default_vocabulary()

SEGMENTS = {"reaching": 1.0, "swipping": 2.0, "flipping": 3.0, "back": 4.0}
#: (K, D) of master, slave, coupling per segment, as in the files' first two lines
GMMS = {
    "reaching": {"masterDyn.gmm": (1, 6), "slaveDyn.gmm": (1, 8), "couplingDyn.gmm": (8, 6)},
    "swipping": {"masterDyn.gmm": (1, 6), "slaveDyn.gmm": (1, 8), "couplingDyn.gmm": (8, 6)},
    "flipping": {"masterDyn.gmm": (1, 6), "slaveDyn.gmm": (1, 8), "couplingDyn.gmm": (8, 6)},
    "back": {"masterDyn.gmm": (1, 6), "slaveDyn.gmm": (4, 8), "couplingDyn.gmm": (8, 6)},
}


@pytest.fixture(scope="module")
def pancake():
    if not (PANCAKE / "reaching" / "constraints.yaml").is_file():
        pytest.skip(f"reference data absent: {PANCAKE} (the PR2 pancake specs of ../shared/data); "
                    "conformance tests need it, unit tests do not")
    return PANCAKE


@pytest.mark.parametrize("name", SEGMENTS)
def test_pr2_spec_loads_unchanged(pancake, name):
    path = pancake / name / "constraints.yaml"
    (seg,) = load_spec_file(path, VOCAB)
    assert seg.id == SEGMENTS[name] and seg.object == "oven" and seg.threshold == 0.002
    (cds,) = seg.model
    assert cds.modeltype == "CDS"
    assert [(f.name, f.gmmtype, f.dt) for f in cds.modelfile] == [
        ("masterDyn.gmm", "Master", None), ("slaveDyn.gmm", "Slave", None), ("couplingDyn.gmm", "Coupling", None)]
    assert cds.modelfile[2].input.dim == ("*", "*") and cds.modelfile[2].output.dim == ("*",)
    r = seg.attractor[:3, :3]
    assert abs(r @ r.T - __import__("numpy").eye(3)).max() < 1.5e-4
    # lossless through RDF and back to YAML
    specs = [seg]
    assert graph_to_specs(specs_to_graph(specs, file_graph_iri(path))) == specs
    assert load_spec_file(path, VOCAB) == specs and "masterDyn.gmm" in dump_spec_yaml(seg)


@pytest.mark.parametrize("name", SEGMENTS)
def test_pr2_gmms_parse_with_their_k_and_d(pancake, name):
    for file, (k, d) in GMMS[name].items():
        g = read_lasa_gmm(pancake / name / file)
        assert (g.n_components, g.dim) == (k, d), file
        assert g.means.shape == (k, d) and g.covariances.shape == (k, d, d)
        assert abs(g.priors.sum() - 1) < 1e-5


def test_pr2_folder_loads_into_the_kb(pancake):
    with KnowledgeBase.open(":memory:", VOCAB) as kb:
        reps = kb.load([pancake])
        assert sorted(r.segments[0] for r in reps) == [1.0, 2.0, 3.0, 4.0]
        assert len(kb.models()) == 12
        assert {r["object"] for r in kb.segments()} == {"oven"}
