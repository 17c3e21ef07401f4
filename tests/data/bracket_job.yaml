# A whole job of both arms: the carry arm picks the workpiece in front of the box, places
# it inside, retreats and parks along the rail; the weld arm slides in from its park,
# welds two seams on the bracket the part lay on (one along the rail, one in the plane)
# and slides back to its park. (The browser tests' job until scenes/weld_job.yaml.)
name: bracket job
plane:
  origin: [0.05, 0.10]
  size: [1.00, 0.90]
  rail: 0.0
grid: [40, 40]
obstacles:
  - name: outer front side
    rect: [0.35, 0.19, 0.40, 0.62]
    depth: [-0.30, 0.30]
    weight: 5.0
  - name: inner front side
    rect: [0.50, 0.19, 0.55, 0.58]
    depth: [-0.30, 0.30]
    weight: 4.0
  - name: back side
    rect: [1.00, 0.19, 1.05, 0.85]
    depth: [-0.30, 0.30]
    weight: 3.0
  - name: ceiling
    rect: [0.30, 0.85, 1.05, 1.00]
    depth: [-0.35, 0.35]
    weight: 2.0
  - name: bottom
    rect: [0.35, 0.10, 1.05, 0.19]
    depth: [-0.30, 0.30]
    weight: 1.0
  - name: bracket
    rect: [0.1575, 0.2303, 0.2175, 0.2453]
    depth: [-0.30, 0.30]
    weight: 1.0
start: [0.15, 0.40]
goal: [0.7875, 0.24625]
payload:
  name: workpiece
  box: [0.10, 0.10, 0.04]
weld:
  torch_angle_deg: 0
  seams:
    - name: bracket edge
      from: [0.165, -0.05, 0.2453]
      to: [0.165, 0.05, 0.2453]
      between: [bracket, bottom]
    - name: bracket top
      from: [0.165, 0.0, 0.2453]
      to: [0.21, 0.0, 0.2453]
      between: [bracket, bottom]
task:
  - goal: [0.1875, 0.29125]
    then: pick
  - goal: [0.7875, 0.24625]
    then: place
  - arm: carry
    goal: park
  - arm: weld
    weld: bracket edge
  - arm: weld
    weld: bracket top
  - arm: weld
    goal: park

cost:
  method: paper
  C: auto
  combine: max
  empirical:
    rings: [8, 4, 2]
search:
  connectivity: 4
  heuristic_weight: 1.0
  arm_constraints: true
