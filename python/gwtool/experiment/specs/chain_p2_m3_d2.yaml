# The paper's best scenario (also its 3D validation): P2, then M3 from it, then D2 from M3.
name: chain_p2_m3_d2
phantom: lad2d
seeds: [0]
episodes: 1000
nodes:
  P2: {preset: P2}
  M3: {preset: M3, init: P2}
  D2: {preset: D2, init: {from: M3, reset_head: true}}
