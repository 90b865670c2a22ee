# Fuzz targets (README.md). Each fuzz_<name>.c drives one parser; its seeds are in
# corpus/<name>/ and the inputs that once crashed it in regress/<name>/.
#
# With -Dfuzz=true and clang, each target is a libFuzzer binary, linked against copies of the
# parser libraries built with coverage instrumentation (-fsanitize=fuzzer-no-link: the code
# under test must be instrumented or the fuzzer is blind), and is a test in the 'stress' and
# 'fuzz' suites: run_target.sh replays regress/<name>/, then fuzzes for fuzz_seconds over a
# copy of the corpus in the build folder. Without it, each target is built with
# replay_main.c instead and replays its corpus and regression inputs once, in the 'fuzz'
# suite, with whatever compiler and sanitizers the build has.
fuzz_targets = {
  'http' : 'proto',
  'job' : 'proto',
  'batch' : 'proto',
  'scene' : 'proto',
  'exr' : 'proto',
  'grid' : 'worker',
  'serve_line' : 'worker',
}

# A grid with one node of each level is about 300 KB: made here rather than committed.
make_seeds = executable('make_seeds', 'make_seeds.c', dependencies : [exrcore_dep])
grid_leaf_seed = custom_target('fuzz_grid_leaf_seed', output : 'one_leaf.nvdb',
  command : [make_seeds, 'grid-leaf', '@OUTPUT@'])
extra_seeds = {'grid' : [grid_leaf_seed]}

fuzz_build = get_option('fuzz')
if fuzz_build and cc.get_id() != 'clang'
  warning('-Dfuzz=true needs clang (CC=clang meson setup ...): fuzz targets only replay')
  fuzz_build = false
endif

if fuzz_build
  fuzz_cov_args = ['-fsanitize=fuzzer-no-link,address,undefined',
                   '-fno-sanitize-recover=undefined']
  fuzz_link_args = ['-fsanitize=fuzzer,address,undefined']
  fuzz_proto_lib = static_library('xsproto_fuzz', proto_wire_sources + proto_img_sources,
    include_directories : root_inc,
    c_args : fuzz_cov_args,
    dependencies : [cjson_dep, png_dep, exrcore_dep, m_dep, http_parser_dep])
  fuzz_proto_dep = declare_dependency(link_with : fuzz_proto_lib,
    include_directories : [root_inc, include_directories('../../proto')],
    dependencies : [cjson_dep, png_dep, exrcore_dep, m_dep, http_parser_dep])
  fuzz_worker_lib = static_library('xsworker_fuzz',
    files('../../worker/grid.c', '../../worker/serve_proto.c'), c_args : fuzz_cov_args,
    include_directories : root_inc,
    dependencies : [cjson_dep, m_dep])
  fuzz_deps = {
    'proto' : fuzz_proto_dep,
    'worker' : declare_dependency(link_with : fuzz_worker_lib,
      include_directories : include_directories('../../worker'),
      dependencies : [fuzz_proto_dep]),
  }
  bash = find_program('bash')
  fuzz_exes = []
  foreach name, lib : fuzz_targets
    exe = executable('fuzz_' + name, ['fuzz_' + name + '.c', 'fuzz_support.c'],
      dependencies : [fuzz_deps[lib]],
      c_args : ['-fsanitize=fuzzer,address,undefined', '-fno-sanitize-recover=undefined'],
      link_args : fuzz_link_args)
    fuzz_exes += exe
    test('fuzz_' + name, bash,
      args : [files('run_target.sh'), exe, 'fuzz_' + name, get_option('fuzz_seconds').to_string(),
              meson.current_build_dir() / 'work' / name,
              meson.current_source_dir() / 'corpus' / name,
              meson.current_source_dir() / 'regress' / name] + extra_seeds.get(name, []),
      depends : extra_seeds.get(name, []),
      suite : ['stress', 'fuzz'],
      timeout : get_option('fuzz_seconds') * 2 + 300,
      env : {'UBSAN_OPTIONS' : 'print_stacktrace=1:halt_on_error=1'})
  endforeach
  alias_target('fuzz-targets', fuzz_exes + [grid_leaf_seed])
else
  replay_deps = {'proto' : proto_dep, 'worker' : worker_dep}
  foreach name, lib : fuzz_targets
    exe = executable('fuzz_' + name + '_replay',
      ['fuzz_' + name + '.c', 'fuzz_support.c', 'replay_main.c'],
      dependencies : [replay_deps[lib]])
    test('fuzz_' + name + '_replay', exe,
      args : [meson.current_source_dir() / 'corpus' / name,
              meson.current_source_dir() / 'regress' / name] + extra_seeds.get(name, []),
      suite : 'fuzz', timeout : 300,
      env : {'UBSAN_OPTIONS' : 'print_stacktrace=1:halt_on_error=1'})
  endforeach
endif
