# xsclient: the command-line client of xsd. Everything is in the static library, so tests
# link exactly the code that ships; main.c only calls xsc_main. Of proto/ it links only the
# wire library (proto_wire_dep): no OpenEXR, no libpng.
client_sources = files(
  'http_client.c',
  'api.c',
  'job.c',
  'show.c',
  'progress.c',
  'follow.c',
  'commands.c',
  'cmd_batch.c',
  'cli.c',
)

xsclient_lib = static_library('xsclient', client_sources,
  dependencies : [proto_wire_dep, m_dep])

client_dep = declare_dependency(link_with : xsclient_lib,
  include_directories : include_directories('.'),
  dependencies : [proto_wire_dep, m_dep])

xsclient = executable('xsclient', 'main.c', dependencies : [client_dep], install : true)
