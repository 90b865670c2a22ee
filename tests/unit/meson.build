# Each tests/unit/test_<module>.c is one executable in the `unit` suite. A file is picked up
# as soon as it exists, so adding a test never needs an edit here. Tests link the same static
# libraries the binaries ship.
unit_tests = {
  'test_error' : proto_dep,
  'test_args' : proto_dep,
  'test_vocab' : proto_dep,
  'test_scene' : proto_dep,
  'test_path' : proto_dep,
  'test_image' : proto_dep,
  'test_exr' : proto_dep,
  'test_png' : proto_dep,
  'test_http' : proto_dep,
  'test_http_answer' : proto_wire_dep,
  'test_job' : proto_dep,
  'test_batch' : proto_dep,
  'test_fields' : proto_dep,
  'test_density' : worker_dep,
  'test_majorant' : worker_dep,
  'test_bounds' : worker_dep,
  'test_majorant_render' : worker_dep,
  'test_mesh' : worker_dep,
  'test_ref' : worker_dep,
  'test_phase' : worker_dep,
  'test_sampler' : worker_dep,
  'test_physics' : worker_dep,
  'test_lights_far' : worker_dep,
  'test_medium_xf' : worker_dep,
  'test_regularise' : worker_dep,
  'test_equi_area' : worker_dep,
  'test_light_tree' : worker_dep,
  'test_lighttrace' : worker_dep,
  'test_sph_rect' : worker_dep,
  'test_residual' : worker_dep,
  'test_glow' : worker_dep,
  'test_render' : worker_dep,
  'test_estimators' : worker_dep,
  'test_saliency' : worker_dep,
  'test_xsmap' : worker_dep,
  'test_serve_proto' : worker_dep,
  'test_prepass' : worker_dep,
  'test_cost' : [worker_dep, daemon_dep],
  'test_metrics' : worker_dep,
  'test_filter' : worker_dep,
  'test_vdp_calib' : worker_dep,
  'test_store' : daemon_dep,
  'test_tiler' : daemon_dep,
  'test_slurm_util' : daemon_dep,
  'test_stats' : daemon_dep,
  'test_persist_retry' : daemon_dep,
  'test_tile_timeout' : daemon_dep,
}
foreach name, dep : unit_tests
  if fs.exists(name + '.c')
    exe = executable(name, name + '.c', dependencies : [dep],
      c_args : ['-DXS_TEST_DATA="' + meson.current_source_dir() / 'data' + '"'])
    test(name, exe, suite : 'unit', timeout : 300,
      env : {'XS_SOURCE_ROOT' : meson.project_source_root()})
  endif
endforeach

# proto/fsutil.c's test watches and fails the system calls of the atomic write, by name at
# link time (see the file's comment).
test('test_fsutil', executable('test_fsutil', 'test_fsutil.c', dependencies : [proto_dep],
    link_args : ['-Wl,--wrap=write,--wrap=fsync,--wrap=close,--wrap=rename']),
  suite : 'unit', timeout : 60)

# The golden corpus of the JSON readers (tests/data/fields/): every answer of the scene, job
# and batch parsers on the shipped scenes, the fuzz corpora and the hand-made cases (written
# here by make_cases.py), against the fuzzers' scratch scene root.
fields_cases = custom_target('fields_cases', output : 'fields_cases.txt', capture : true,
  input : meson.project_source_root() / 'tests/data/fields/make_cases.py',
  command : [find_program('python3'), '@INPUT@'])
test('test_fields_golden', executable('test_fields_golden', 'test_fields_golden.c',
    meson.project_source_root() / 'tests/fuzz/fuzz_support.c', dependencies : [proto_dep],
    include_directories : include_directories('../fuzz')),
  suite : 'unit', timeout : 300, depends : [fields_cases],
  env : {'XS_SOURCE_ROOT' : meson.project_source_root(),
         'XS_FIELDS_CASES' : fields_cases.full_path()})
