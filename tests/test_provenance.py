"""The provenance record written beside every result."""

import re

from sb3_noisy_a3c.common.provenance import provenance, provenance_markdown


def test_provenance_names_the_commit_the_machine_and_its_cpu():
    info = provenance()
    assert re.fullmatch(r"[0-9a-f]{40}(-dirty)?|unknown", info["commit"])
    assert info["command"].startswith("python ")
    # seeded float results repeat on the same CPU only: the model and torch's kernels are recorded
    model, kernels = info["cpu"].split(", torch kernels ")
    assert model.strip() and kernels.strip()
    markdown = provenance_markdown(info)
    for key in ("commit", "machine", "cpu", "torch"):
        assert f"- {key}: `" in markdown
