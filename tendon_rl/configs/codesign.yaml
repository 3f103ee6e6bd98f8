# `python -m tendon_rl.codesign`: the typed config (tendon_rl/codesign/config.py); `--help` lists it.
defaults:
  - codesign_schema
  # body=NAME: leg (the paper's), myoelbow, motorfinger, myofinger, mjcf (body.path=FILE),
  #   feedback_leg (the kinematic-feedback study's)
  - body: leg
  - override hydra/job_logging: none
  - _self_

# codesign writes only into `out`: no Hydra run directory, no .hydra/ copy.
hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
  help:
    template: ${tendon_rl.codesign_help:}
