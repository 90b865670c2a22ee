exrtool = executable('exrtool', 'exrtool.c', dependencies : [proto_dep])

integration_env = {
  'XSWORKER' : xsworker.full_path(),
  'EXRTOOL' : exrtool.full_path(),
  'XSCLIENT' : xsclient.full_path(),
  'XS_SOURCE_ROOT' : meson.project_source_root(),
}
foreach name : ['test_cli_render', 'test_cli_errors', 'test_cli_prepass', 'test_worker_serve', 'test_cli_assets',
              'test_validation_scenes', 'test_bench_paper']
  test(name, find_program(name + '.sh'), suite : 'integration', timeout : 600,
    env : integration_env, depends : [xsworker, exrtool])
endforeach

# The sources as .clang-format formats them.
test('test_format', find_program('test_format.sh'), suite : 'integration', timeout : 300,
  env : integration_env)

test('test_client', find_program('test_client.sh'), suite : 'integration', timeout : 300,
  env : integration_env, depends : [xsclient])
# xsclient refuses a socket whose folder another user could have put it in.
test('test_client_sockdir', find_program('test_client_sockdir.sh'), suite : 'integration',
  timeout : 120, env : integration_env, depends : [xsclient])

# xsd with real workers on loopback (a Unix socket and TCP on 127.0.0.1).
jsontool = executable('jsontool', 'jsontool.c', dependencies : [cjson_dep, m_dep])
xsd_env = integration_env + {'XSD' : xsd.full_path(), 'JSONTOOL' : jsontool.full_path()}
# Every shipped scene in every mode, and the PNG preview's --exposure, through xsworker render.
foreach name : ['test_cli_scenes', 'test_cli_exposure']
  test(name, find_program(name + '.sh'), suite : 'integration', timeout : 300,
    env : xsd_env, depends : [xsworker, exrtool, jsontool])
endforeach
foreach name : ['test_xsd_render', 'test_xsd_faults', 'test_xsd_restart', 'test_xsd_control',
                'test_xsd_errors', 'test_client_xsd', 'test_xsd_batch', 'test_xsd_batch_control',
                'test_web_api', 'test_xsd_batch_loop', 'test_xsd_defaults', 'test_demo',
                'test_xsd_crash_writes']
  test(name, find_program(name + '.sh'), suite : 'integration', timeout : 300,
    env : xsd_env, depends : [xsd, xsworker, xsclient, exrtool, jsontool])
endforeach

# Deployment: the systemd unit, the example config, a config-driven xsd, meson install.
test('test_deploy', find_program('test_deploy.sh'), suite : 'integration', timeout : 300,
  env : xsd_env + {'XS_BUILD_ROOT' : meson.project_build_root()},
  depends : [xsd, xsworker, xsclient, jsontool])
# The Slurm backend on a private single-node Slurm (deploy/slurm/slurm-up.sh); skipped (77)
# when not root or when slurm-wlm/munge are missing. test_slurm_timeout waits about 1-1.5 min
# for Slurm's own time limit (whole minutes, checked every 30 s).
foreach name : ['test_slurm_render', 'test_slurm_faults', 'test_slurm_arrays',
                 'test_slurm_timeout']
  test(name, find_program(name + '.sh'), suite : 'integration', timeout : 300,
    env : xsd_env, depends : [xsd, xsworker, xsclient, exrtool, jsontool], is_parallel : false)
endforeach
# Faults across nodes on a private 3-node Slurm (deploy/slurm/cluster-up.sh: one network, UTS
# and mount namespace per slurmd); skipped (77) without root, slurm-wlm/munge or namespaces.
# About 3.3 min together here (down and freeze wait ~25 s for Slurm to mark a node DOWN).
foreach name : ['test_slurm_nodes_crash', 'test_slurm_nodes_kill9',
              'test_slurm_nodes_down', 'test_slurm_nodes_freeze', 'test_slurm_nodes_drain']
  test(name, find_program(name + '.sh'), suite : 'integration', timeout : 300,
    env : xsd_env, depends : [xsd, xsworker, xsclient, exrtool, jsontool], is_parallel : false)
endforeach
# The web page in headless Chromium (skips when chromium or tests/web/node_modules is absent).
test('test_web_browser', find_program('test_web_browser.sh'), suite : 'integration',
  timeout : 400, env : xsd_env + {'XS_BUILD_DIR' : meson.current_build_dir()},
  depends : [xsd, xsworker, jsontool])

# Invariance: every shipped and validation scene translated (up to 1e5 units), rotated and
# uniformly scaled by scenetool must render the same image within its noise (exrtool regions),
# plus the analytic quad-light and emissive-sphere regression scenes of issue 13.
scenetool = executable('scenetool', 'scenetool.c', dependencies : [cjson_dep, m_dep])
test('test_invariance', find_program('test_invariance.sh'), suite : 'integration', timeout : 600,
  env : integration_env + {'SCENETOOL' : scenetool.full_path()},
  depends : [xsworker, exrtool, scenetool])
