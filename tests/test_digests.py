"""The laws of identities and their digests (``tendon_rl.identity``): a digest names the
identity's content, not how it was written down; what is not identity changes no digest;
a refusal names every part that differs, on either side."""

from dataclasses import dataclass, field

from tendon_rl import identity as identity_


@dataclass
class Run:
    seed: int = 0
    stiffness: float = 5000.0
    out: str = "outputs"
    progress: bool = True
    algo: dict = field(default_factory=lambda: {"lr": 0.001, "epochs": 4})


def test_a_digest_is_of_the_content_not_of_the_order_it_was_written_in():
    a = {"seed": 1, "algo": {"lr": 0.001, "epochs": 4}, "stiffness": [1000.0, 2000.0]}
    b = {"stiffness": [1000.0, 2000.0], "algo": {"epochs": 4, "lr": 0.001}, "seed": 1}
    assert identity_.digest(a) == identity_.digest(b)
    assert len(identity_.digest(a)) == 64 and int(identity_.digest(a), 16) >= 0  # sha256, hex
    for other in ({**a, "seed": 2}, {**a, "algo": {"lr": 0.001, "epochs": 5}}, {**a, "stiffness": [2000.0, 1000.0]},
                  {**a, "extra": None}):
        assert identity_.digest(other) != identity_.digest(a)


def test_what_is_not_identity_is_left_out_and_changes_no_digest():
    ignore = ("out", "progress")
    held = identity_.of(Run(), ignore)
    assert set(held) == {"seed", "stiffness", "algo"}
    elsewhere = identity_.of(Run(out="/elsewhere", progress=False), ignore)
    assert elsewhere == held and identity_.digest(elsewhere) == identity_.digest(held)
    assert identity_.of(Run(seed=1), ignore) != held
    assert identity_.of({"seed": 0, "out": "x"}, ("out",)) == {"seed": 0}  # a dict as a dataclass


def test_differences_name_each_part_that_differs_on_either_side():
    held = {"seed": 0, "algo": {"lr": 0.001}, "gone": 1}
    now = {"seed": 0, "algo": {"lr": 0.002}, "numerics": 2}
    assert identity_.differences(held, now) == ["algo", "gone", "numerics"]
    assert identity_.differences(now, held) == ["algo", "gone", "numerics"]
    assert identity_.differences(held, dict(held)) == []
