# The reach study's data (`modex eval reach`): random-exploration transitions the models train on
# and their epochs, per hand and setting. `--quick true` gives every cell `quick`; the flags
# --transitions-qs/-seq and --epochs-qs/-seq override both. The learning rate (1e-3, --lr) and the
# early stop (patience 10) are the project's for every cell.
quick:                       # the project's choice: the same small data for every hand
  quasi_static: {transitions: 10000, epochs: 150}
  sequential: {transitions: 20000, epochs: 30}
cells:                       # where modex-facts.md gives the authors' figures; the rest as `quick`
  myohand:
    sequential: {transitions: 100000, epochs: 100, source: "the authors' (modex-facts.md)"}
  allegro:
    quasi_static: {transitions: 10000, epochs: 150, source: "the authors' transitions (modex-facts.md)"}
