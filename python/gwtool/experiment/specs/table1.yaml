# The paper's experiment graph (Kweon et al., Table 1): every model three times, as in the paper.
# P1 and M1 use the demonstrations (the paper: 10 human episodes per proximal and medial target, 40 in
# all); without recorded ones (`gwtool experiment run table1 --demos DIR`) the `demos` node has the
# scripted expert write 10 per target. M2/M3 transfer from P1/P2, D1/D2 from M3 (D2 re-initialises the
# final layer). Seed k of a model transfers from seed k of its parent.
name: table1
phantom: lad2d
seeds: [0, 1, 2]
episodes: 1000
nodes:
  demos: {kind: demos, targets: [prox-main, prox-side, med-main, med-side], episodes: 10}
  P1: {preset: P1, demos: demos}
  P2: {preset: P2}
  M1: {preset: M1, demos: demos}
  M2: {preset: M2, init: P1}
  M3: {preset: M3, init: P2}
  D1: {preset: D1, init: M3}
  D2: {preset: D2, init: {from: M3, reset_head: true}}
