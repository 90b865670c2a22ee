proto_sources = files(
  'error.c',
  'scene.c',
  'path.c',
  'image.c',
  'exr.c',
  'png.c',
  'fsutil.c',
  'tilesum.c',
  'lightsum.c',
  'buf.c',
  'http.c',
  'job.c',
  'xsmap.c',
  'jsonpath.c',
  'batch.c',
)

# The socket folder rule (sockdir_rule.h), libc only: xsd through proto_dep, and xsclient,
# which links nothing else of proto/.
sockdir_rule_lib = static_library('xssockdir', files('sockdir_rule.c'))

proto_lib = static_library('xsproto', proto_sources,
  dependencies : [cjson_dep, png_dep, exrcore_dep, m_dep, http_parser_dep])

proto_dep = declare_dependency(link_with : [proto_lib, sockdir_rule_lib],
  include_directories : include_directories('.'),
  dependencies : [cjson_dep, png_dep, exrcore_dep, m_dep, http_parser_dep])
