"""The runs of the spectral evidence: per head, λ-conditioned and band-as-channel fields on
every band, and both on the even bands only (the odd ones held out)."""

from __future__ import annotations

from dataclasses import dataclass, field

from nesp_s2l2.data.spectral import band_name

__all__ = ["HEAD_LABEL", "EvidenceRun", "nm_list", "evidence_runs"]

HEAD_LABEL = {"s2l2": "S2L2", "duff": "Duff"}


@dataclass
class EvidenceRun:
    """One training run of the evidence: ``<out>/runs/<name>``."""

    name: str
    head: str
    kind: str  # lambda | channels | heldout | channels_even
    overrides: list[str] = field(default_factory=list)

    @property
    def label(self) -> str:
        what = {
            "lambda": "λ-conditioned",
            "channels": "band-as-channel",
            "heldout": "λ-conditioned, even bands",
            "channels_even": "band-as-channel, even bands",
        }[self.kind]
        return f"{HEAD_LABEL.get(self.head, self.head)} {what}"


def nm_list(values: list[float]) -> str:
    return "[" + ", ".join(band_name(v) for v in values) + "]"


def evidence_runs(bands_nm: list[float], heads: tuple[str, ...]) -> list[EvidenceRun]:
    """The runs of the evidence for a dataset's bands (:mod:`nesp_s2l2.experiments.spectral`)."""
    even, odd = nm_list(bands_nm[::2]), nm_list(bands_nm[1::2])
    runs = []
    for kind, extra in (
        ("lambda", ["model.spectral=true"]),
        ("channels", ["model.spectral=false"]),
        ("heldout", ["model.spectral=true", f"data.bands_nm={even}", f"eval.bands_nm={odd}"]),
        ("channels_even", ["model.spectral=false", f"data.bands_nm={even}"]),
    ):
        for head in heads:
            name = f"{kind}_{head}"
            runs.append(
                EvidenceRun(
                    name, head, kind, [f"model.head={head}", f"name=spectral_{name}", *extra]
                )
            )
    return runs
