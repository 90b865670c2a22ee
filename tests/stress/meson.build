stress_tests = ['test_stability']
foreach name : stress_tests
  exe = executable(name, name + '.c', dependencies : [worker_dep])
  test(name, exe, suite : 'stress', timeout : 900)
endforeach

# Real processes under faults, load and hostile input; each script writes its counts to
# build/stress-counts/, which report.sh turns into the table of tests/stress/README.md.
stress_env = xsd_env + {'STRESS_COUNTS' : meson.project_build_root() / 'stress-counts'}
foreach name : ['test_xsd_kill_loop', 'test_xsd_corrupt_tile', 'test_xsd_isolation',
              'test_xsd_worker_faults', 'test_xsd_disk_full',
              'test_xsd_load', 'test_xsd_hostile']
  test(name, find_program(name + '.sh'), suite : 'stress', timeout : 400,
    env : stress_env, depends : [xsd, xsworker, xsclient, exrtool, jsontool])
endforeach
