title: FE step cost, 100 x 20 x 20 box of 1 mm hex8_reduced concrete cubes (benchmarks/fe_kernel.py's mesh)
# The whole explicit step through `arlequin run`, to compare with the kernel-only loop of
# benchmarks/fe_kernel.py on the same mesh and the same initial Gaussian velocity pulse.
# Outputs every 1 us (about every 4 steps); benchmarks/fe_kernel.py also times it with every
# output sampled every step (--set output.energy.every=null --set output.probes.0.every=null).

materials:
  concrete:
    model: elastic
    density: 2300
    young: 30 GPa
    poisson: 0.22

parts:
  box:
    kind: fe
    material: concrete
    mesh:
      box: {min: [0, 0, 0], max: ["100 mm", "20 mm", "20 mm"], cells: [100, 20, 20]}
    element: hex8_reduced
    hourglass: 0.05

initial:
  - velocity: ["exp(-0.025*(x*1000 - 50)**2)", 0, 0]

time:
  end: 50 us
  safety: 0.9

output:
  fields: null
  energy: {every: 1 us}
  probes:
    - {name: centre, point: ["50 mm", "10 mm", "10 mm"], quantity: velocity, component: x, every: 1 us}
