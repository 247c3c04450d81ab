"""A reader of gama-local's own adjustment output (gama-local-adjustment XML), which
the network tests compare snoop's adjustment with (tests/network_reference.py)."""
from __future__ import annotations

from dataclasses import dataclass

from snoop.errors import InputError
from snoop.io.gama import parse_xml


@dataclass
class GamaAdjustedObservation:
    """One observation of gama-local-adjustment XML, in Gama's units (metres and gon for
    obs/adj; mm and cc for stdev, err-obs, err-adj; f in percent)."""

    tag: str
    line: int
    from_id: str | None
    to_id: str | None
    left_id: str | None
    right_id: str | None
    obs: float
    adj: float
    stdev: float | None
    qrr: float | None
    f: float | None
    std_residual: float | None
    err_obs: float | None
    err_adj: float | None

    @property
    def redundancy(self) -> float:
        """The redundancy number r from Gama's f = 100 (1 - sqrt(1 - r))."""
        return 1.0 - (1.0 - self.f / 100.0) ** 2


@dataclass
class GamaAdjustment:
    """What the tests need of gama-local's output: counts, sigma0, coordinates (metres;
    ``constrained`` lists the ids printed with capital X/Y/Z), orientations (gon)."""

    path: str
    counts: dict               # observations-summary: distances, directions, ...
    equations: int
    unknowns: int
    degrees_of_freedom: int
    defect: int
    sum_of_squares: float
    sigma_apriori: float
    sigma_aposteriori: float
    sigma_used: str
    fixed: dict
    approximate: dict
    adjusted: dict             # id -> {"x": .., "y": .., "z": ..}
    constrained: set
    orientations: dict         # id -> (approx, adj) in gon, in input order (list of tuples)
    observations: list

    @property
    def m0_used(self) -> float:
        return self.sigma_apriori if self.sigma_used == "apriori" else self.sigma_aposteriori


def read_gama_adjustment(path) -> GamaAdjustment:
    """Read gama-local's XML output (schema gama-local-adjustment)."""
    root = parse_xml(path)
    if root.tag != "gama-local-adjustment":
        raise InputError(path, root.line, f"root element is <{root.tag}>, want <gama-local-adjustment>")

    def first(el, tag):
        found = el.find(tag)
        if not found:
            raise InputError(path, el.line, f"<{el.tag}> has no <{tag}>")
        return found[0]

    def num(el, tag):
        return float(first(el, tag).text)

    summary = first(root, "network-processing-summary")
    counts = {c.tag: int(c.text) for c in first(summary, "observations-summary").children}
    pe = first(summary, "project-equations")
    sd = first(summary, "standard-deviation")
    coords = first(root, "coordinates")

    def points(section_tag):
        out, caps = {}, set()
        secs = coords.find(section_tag)
        for p in (secs[0].find("point") if secs else []):
            pid = first(p, "id").text.strip()
            d = {}
            for c in p.children:
                if c.tag.lower() in ("x", "y", "z"):
                    d[c.tag.lower()] = float(c.text)
                    if c.tag.isupper():
                        caps.add(pid)
            out[pid] = d
        return out, caps

    fixed, _ = points("fixed")
    approx, _ = points("approximate")
    adjusted, caps = points("adjusted")
    orient = {}
    for sec in root.find("orientation-shifts") + coords.find("orientation-shifts"):
        for o in sec.find("orientation"):
            orient.setdefault(first(o, "id").text.strip(), []).append((num(o, "approx"), num(o, "adj")))
    obs = []
    for sec in root.find("observations"):
        for o in sec.children:
            def opt(tag):
                f = o.find(tag)
                return float(f[0].text) if f else None

            def ids(tag):
                f = o.find(tag)
                return f[0].text.strip() if f else None
            obs.append(GamaAdjustedObservation(
                o.tag, o.line, ids("from"), ids("to"), ids("left"), ids("right"), num(o, "obs"), num(o, "adj"),
                opt("stdev"), opt("qrr"), opt("f"), opt("std-residual"), opt("err-obs"), opt("err-adj")))
    return GamaAdjustment(
        path=str(path), counts=counts, equations=int(num(pe, "equations")), unknowns=int(num(pe, "unknowns")),
        degrees_of_freedom=int(num(pe, "degrees-of-freedom")), defect=int(num(pe, "defect")),
        sum_of_squares=num(pe, "sum-of-squares"), sigma_apriori=num(sd, "apriori"),
        sigma_aposteriori=num(sd, "aposteriori"), sigma_used=first(sd, "used").text.strip(),
        fixed=fixed, approximate=approx, adjusted=adjusted, constrained=caps, orientations=orient,
        observations=obs)
