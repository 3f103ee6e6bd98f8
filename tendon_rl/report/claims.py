"""A claim of the paper, its checks and verdicts: the machinery every experiment's claims use."""

from __future__ import annotations

from dataclasses import dataclass, field

from tendon_rl.report.fmt import fk

HOLDS, FAILS, NOT_TESTABLE = "HOLDS", "DOES NOT HOLD", "NOT TESTABLE"
#: The range of K the paper calls "mid-range" (claims 2, 4 and 5), N/m, both ends included.
MID_RANGE = (2000.0, 10000.0)


@dataclass
class Check:
    """One testable part of a claim: the rule, its verdict and the numbers behind it."""

    name: str
    statement: str
    rule: str
    verdict: str
    evidence: list[str] = field(default_factory=list)
    reason: str = ""  # why NOT TESTABLE
    decisive: bool = True  # False: reported, but does not enter the claim's verdict


@dataclass
class Claim:
    """A claim of the paper with its checks. ``verdict``: HOLDS, DOES NOT HOLD or NOT TESTABLE."""

    id: str
    statement: str
    figure: str
    checks: list[Check]

    @property
    def verdict(self) -> str:
        """DOES NOT HOLD if a decisive check fails; NOT TESTABLE if none could be tested; else HOLDS."""
        dec = [c for c in self.checks if c.decisive]
        if any(c.verdict == FAILS for c in dec):
            return FAILS
        if all(c.verdict == NOT_TESTABLE for c in dec):
            return NOT_TESTABLE
        return HOLDS

    @property
    def untested(self) -> list[Check]:
        return [c for c in self.checks if c.decisive and c.verdict == NOT_TESTABLE]


def untestable(name, statement, rule, reason, decisive=True) -> Check:
    """A check that could not be made, with the reason."""
    return Check(name, statement, rule, NOT_TESTABLE, [], reason, decisive)


def mid_range_split(ks, lo_mid, hi_mid):
    """The ends and the mid-range K of a sorted K list, and why a mid-range claim cannot be
    tested on it ("" if it can): the lowest K must lie below the mid-range, the highest above
    it, and some K within it."""
    k_lo, k_hi = ks[0], ks[-1]
    mid = [k for k in ks if lo_mid <= k <= hi_mid and k not in (k_lo, k_hi)]
    if not k_lo < lo_mid:
        reason = f"the lowest K in the table ({fk(k_lo)}) is not below the mid-range"
    elif not k_hi > hi_mid:
        reason = f"the highest K in the table ({fk(k_hi)}) is not above the mid-range"
    elif not mid:
        reason = f"no K value in the mid-range [{fk(lo_mid)}, {fk(hi_mid)}]"
    else:
        reason = ""
    return k_lo, k_hi, mid, reason


def verdict(ok: bool) -> str:
    return HOLDS if ok else FAILS


def claims_section(claims: list[Claim]) -> list[str]:
    """The report's claims section: each claim's verdict, then its checks' rules and evidence."""
    lines = ["## Claims of the paper", ""]
    if not claims:
        return lines + ["No claim concerns the experiments in this table.", ""]
    lines += ["Verdicts follow the rules stated with each claim; a check marked *supplementary* is "
              "reported but does not enter the verdict.", ""]
    for cl in claims:
        v = cl.verdict
        tail = ""
        if v == NOT_TESTABLE:
            tail = ": " + "; ".join(f"{c.name}: {c.reason}" for c in cl.untested)
        elif cl.untested:
            tail = " (" + "; ".join(f"part {c.name} not testable: {c.reason}" for c in cl.untested) + ")"
        lines += [f"### Claim {cl.id} ({cl.figure}): **{v}**{tail}", "", f"> {cl.statement}", ""]
        for c in cl.checks:
            sup = " *(supplementary)*" if not c.decisive else ""
            text = c.verdict if c.verdict != NOT_TESTABLE else f"not testable: {c.reason}"
            lines += [f"**{c.name}**{sup}: {c.statement} **{text}**", "", f"- Rule: {c.rule}"]
            lines += [f"- {e}" for e in c.evidence]
            lines.append("")
    return lines
