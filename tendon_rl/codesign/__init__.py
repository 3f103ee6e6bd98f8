"""Co-design: search the three tendons' stiffness together with the controller G2P learns
(``python -m tendon_rl.codesign``). :mod:`.config` (the typed config), :mod:`.search`
(CMA-ES or Optuna, ask/tell), :mod:`.evaluation` (candidates x runs as one G2P batch),
:mod:`.report` (summary, report and figures), :mod:`.command` (the out and the command)."""
