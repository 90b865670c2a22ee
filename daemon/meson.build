# xsd's library: everything the daemon binary runs, linked by the unit tests as well.
daemon_sources = files(
  'store.c',
  'tiler.c',
  'config.c',
  'looplag.c',
  'metrics.c',
  'server.c',
  'sockdir.c',
  'isolation.c',
  'child.c',
  'joblog.c',
  'events.c',
  'prepass.c',
  'tiling.c',
  'stitch.c',
  'farm.c',
  'farm_local.c',
  'tile_timeout.c',
  'farm_slurm.c',
  'slurm_util.c',
  'slurm_files.c',
  'persist_retry.c',
  'jobs.c',
  'scheduler.c',
  'submit.c',
  'batch.c',
  'batch_view.c',
  'readq.c',
  'serialq.c',
  'routes.c',
  'daemon.c',
  'stats.c',
  'reply.c',
  'web.c',
  'views.c',
  'study.c',
)

# Where the web page's files are (web.h): installed, or the source tree's for a build-tree xsd.
web_install_dir = get_option('prefix') / get_option('datadir') / 'xsfarm' / 'web'
daemon_c_args = [
  '-DXS_WEB_INSTALL_DIR="' + web_install_dir + '"',
  '-DXS_WEB_SOURCE_DIR="' + meson.project_source_root() / 'web' + '"',
  '-DXS_BUILD_ROOT="' + meson.project_build_root() + '"',
]

daemon_lib = static_library('xsdaemon', daemon_sources, c_args : daemon_c_args,
  dependencies : [proto_dep, sqlite_dep, m_dep, uv_dep, thread_dep])

daemon_dep = declare_dependency(link_with : daemon_lib,
  include_directories : include_directories('.'),
  dependencies : [proto_dep, sqlite_dep, m_dep, uv_dep, thread_dep])

xsd = executable('xsd', 'main.c', dependencies : [daemon_dep], install : true)
