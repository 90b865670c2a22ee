# The renderer benchmark. It runs only on request: `meson test --benchmark --suite bench`, or
# `ninja bench` (which shows its output live). -Dbench_scale multiplies its work.
#
# The link wraps xs_geom_intersect and xs_geom_occluded so the benchmark can count the
# integrator's ray kinds and build a raw Embree mix in the same proportions (see the comment at
# the top of bench_render.c), and xs_density_eval to count tracking's density lookups; the
# wrappers only forward unless counting is switched on.
bench_render = executable('bench_render', 'bench_render.c',
  dependencies : [worker_dep, thread_dep],
  c_args : ['-DXS_BENCH_SCALE=' + get_option('bench_scale').to_string()],
  link_args : ['-Wl,--wrap=xs_geom_intersect', '-Wl,--wrap=xs_geom_occluded',
               '-Wl,--wrap=xs_density_eval'])

benchmark('render', bench_render, suite : 'bench', timeout : 1800)

run_target('bench', command : [bench_render])

bench_prepass = executable('bench_prepass', 'bench_prepass.c',
  dependencies : [worker_dep],
  c_args : ['-DXS_BENCH_SCALE=' + get_option('bench_scale').to_string(),
            '-DXS_SCENES_DIR="' + meson.project_source_root() / 'scenes' + '"'])

benchmark('prepass', bench_prepass, suite : 'bench', timeout : 1800)

run_target('bench-prepass', command : [bench_prepass])

# The paper's experiment (issue 7): paper.sh drives the real xsworker over the four test scenes
# and writes tables, CSV and plots under build/bench-paper/. `ninja bench-paper` is the quick
# run (half resolution, a few minutes on two cores), `ninja bench-paper-full` the full one; the
# benchmark runs the quick one unless -Dbench_scale is above 1. exrtool (tests/integration)
# gives it the maps' statistics.
paper_sh = find_program('paper.sh')
paper_env = {
  'XSWORKER' : xsworker.full_path(),
  'EXRTOOL' : exrtool.full_path(),
  'XS_SOURCE_ROOT' : meson.project_source_root(),
  'XS_BUILD_ROOT' : meson.project_build_root(),
}

benchmark('paper', paper_sh, args : [get_option('bench_scale') > 1 ? '--full' : '--quick'],
  suite : 'bench', timeout : 7200, env : paper_env, depends : [xsworker, exrtool])

run_target('bench-paper', command : [paper_sh, '--quick'], env : paper_env,
  depends : [xsworker, exrtool])

run_target('bench-paper-full', command : [paper_sh, '--full'], env : paper_env,
  depends : [xsworker, exrtool])

# The farm (issue 4): farm.sh starts real xsd daemons (private state and socket, loopback TCP)
# for parallel efficiency, API latency under wrk and memory with queued jobs; bench_tiles
# simulates balanced against equal-area tiles from measured tile times, since xsd always
# dispatches the balanced tiling, on every scene for W = 2, 3, 4, 8, and judges the cost map
# of the base commit's xsworker (built once under build/bench-farm/) beside the current one
# (issue 17; figures in COST_RESULTS.md). Part 2 takes 5 to 8 CPU minutes per scene at
# --tile-reps 3; `farm.sh --parts 1,3,4` is the quick rest.
bench_tiles = executable('bench_tiles', 'bench_tiles.c', dependencies : [daemon_dep])

farm_sh = find_program('farm.sh')
farm_env = {
  'XSD' : xsd.full_path(),
  'XSWORKER' : xsworker.full_path(),
  'BENCH_TILES' : bench_tiles.full_path(),
  'JSONTOOL' : jsontool.full_path(),
  'XS_SOURCE_ROOT' : meson.project_source_root(),
  'XS_BUILD_ROOT' : meson.project_build_root(),
}

benchmark('farm', farm_sh, args : ['--scale', get_option('bench_scale').to_string()],
  suite : 'bench', timeout : 1800, env : farm_env,
  depends : [xsd, xsworker, bench_tiles, jsontool])

run_target('bench-farm', command : [farm_sh], env : farm_env,
  depends : [xsd, xsworker, bench_tiles, jsontool])

# The Slurm backend against the local one (issue 5): slurm.sh brings up a private single-node
# Slurm and times the same job through both (submission, polling, end to end). Needs root.
slurm_sh = find_program('slurm.sh')
run_target('bench-slurm', command : [slurm_sh],
  env : farm_env + {'EXRTOOL' : exrtool.full_path()}, depends : [xsd, xsworker, exrtool])
# The same on deploy/slurm/cluster-up.sh's private 3-node cluster (issue 16), with the
# overhead per tile and the share of tasks per node.
run_target('bench-slurm-nodes', command : [slurm_sh, '--nodes', '3'],
  env : farm_env + {'EXRTOOL' : exrtool.full_path()}, depends : [xsd, xsworker, exrtool])

# Noise per second (issue 14): noise.sh against the renderer of the commit before the issue's
# work, built from git into build/bench-noise/base-src (or --base XSWORKER); `--quick` halves
# the films and the references. Figures in build/bench-noise/results.md.
noise_sh = find_program('noise.sh')
noise_env = {
  'XSWORKER' : xsworker.full_path(),
  'EXRTOOL' : exrtool.full_path(),
  'XS_SOURCE_ROOT' : meson.project_source_root(),
  'XS_BUILD_ROOT' : meson.project_build_root(),
}
run_target('bench-noise', command : [noise_sh], env : noise_env, depends : [xsworker, exrtool])
run_target('bench-noise-quick', command : [noise_sh, '--quick'], env : noise_env,
  depends : [xsworker, exrtool])

# Light selection for many lights (issue 14): many_lights.sh renders a road with 100 lamps with
# the previous xsworker (built from git, the commit before the light tree) and the current one
# and prints the CPU time each needs to reach the same relMSE against a converged reference.
# A few minutes on one core; `tests/bench/many_lights.sh --help`.
many_lights_sh = find_program('many_lights.sh')
run_target('bench-lights', command : [many_lights_sh],
  env : {'XSWORKER' : xsworker.full_path(), 'XS_SOURCE_ROOT' : meson.project_source_root(),
         'XS_BUILD_ROOT' : meson.project_build_root()},
  depends : [xsworker])

# The Cycles reference (issue 13): regions compares two renders per channel and 4x4 region;
# bench-cycles (cycles/bench.sh) renders the scenes of cycles/scenes/ with Blender's Cycles and
# xsworker and tabulates their agreement. Needs blender; exits 77 without it.
regions = executable('regions', 'cycles/regions.c', dependencies : [proto_dep])

cycles_sh = find_program('cycles/bench.sh')
run_target('bench-cycles', command : [cycles_sh],
  env : {'XSWORKER' : xsworker.full_path(), 'REGIONS' : regions.full_path(),
         'EXRTOOL' : exrtool.full_path(),
         'XS_SOURCE_ROOT' : meson.project_source_root(),
         'XS_BUILD_ROOT' : meson.project_build_root()},
  depends : [xsworker, regions, exrtool])
