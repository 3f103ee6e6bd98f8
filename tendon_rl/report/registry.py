"""The experiments the report knows, in the order their sections appear. Adding an
experiment: a module beside these with a ``REPORT``, and its line here."""

from tendon_rl.report import adaptation, elasticity, locomotion_g2p, locomotion_ppo, stiffness_sweep

REPORTS = (
    stiffness_sweep.REPORT,
    adaptation.REPORT,
    locomotion_g2p.REPORT,
    locomotion_ppo.REPORT,
    elasticity.REPORT,
)
