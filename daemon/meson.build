# xsd's library: everything the daemon binary runs, linked by the unit tests as well.
daemon_sources = files(
  'store.c',
  'tiler.c',
  'config.c',
  'looplag.c',
  'metrics.c',
  'server.c',
  'isolation.c',
  'child.c',
  'joblog.c',
  'events.c',
  'prepass.c',
  'tiling.c',
  'stitch.c',
  'farm_local.c',
  'persist_retry.c',
  'jobs.c',
  'scheduler.c',
  'submit.c',
  'routes.c',
  'daemon.c',
)

daemon_lib = static_library('xsdaemon', daemon_sources,
  dependencies : [proto_dep, sqlite_dep, m_dep, uv_dep, thread_dep])

daemon_dep = declare_dependency(link_with : daemon_lib,
  include_directories : include_directories('.'),
  dependencies : [proto_dep, sqlite_dep, m_dep, uv_dep, thread_dep])

xsd = executable('xsd', 'main.c', dependencies : [daemon_dep], install : true)
