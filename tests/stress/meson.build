stress_tests = ['test_stability']
foreach name : stress_tests
  exe = executable(name, name + '.c', dependencies : [worker_dep])
  test(name, exe, suite : 'stress', timeout : 900)
endforeach

# Real processes under faults, load and hostile input; each script writes its counts to
# build/stress-counts/, which report.sh turns into the table of tests/stress/README.md.
# Under the sanitizers the renderer is some 20 times slower: the two long fault loops run
# only in the plain build, the others with lighter jobs (XS_STRESS_LIGHT).
sanitized = get_option('b_sanitize') != 'none'
stress_env = xsd_env + {'STRESS_COUNTS' : meson.project_build_root() / 'stress-counts',
                        'XS_STRESS_LIGHT' : sanitized ? '1' : ''}
stress_sh = ['test_xsd_corrupt_tile', 'test_xsd_isolation', 'test_xsd_disk_full',
             'test_xsd_load', 'test_xsd_hostile', 'test_xsd_late_output', 'test_xsd_drain',
             'test_xsd_tile_timeout', 'test_xsd_fields_api']
if not sanitized
  stress_sh += ['test_xsd_kill_loop', 'test_xsd_worker_faults']
endif
foreach name : stress_sh
  test(name, find_program(name + '.sh'), suite : 'stress', timeout : 400,
    env : stress_env, depends : [xsd, xsworker, xsclient, exrtool, jsontool])
endforeach

# `ninja -C build stress-report`: the table of tests/stress/README.md from the last counts.
run_target('stress-report', command : ['bash', files('report.sh'), meson.project_build_root()])
