# Error codes, atomic file writes and the vocabulary (error.h, fsutil.h, vocab.h), libc only:
# every binary links them, xsclient without the rest of proto/.
proto_base_sources = files('error.c', 'fsutil.c', 'vocab.c')
proto_base_lib = static_library('xsprotobase', proto_base_sources)

proto_sources = files(
  'scene.c',
  'fields.c',
  'path.c',
  'image.c',
  'exr.c',
  'png.c',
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
# which links only this and proto_base_lib of proto/.
sockdir_rule_lib = static_library('xssockdir', files('sockdir_rule.c'))

proto_lib = static_library('xsproto', proto_sources,
  dependencies : [cjson_dep, png_dep, exrcore_dep, m_dep, http_parser_dep])

proto_dep = declare_dependency(link_with : [proto_lib, proto_base_lib, sockdir_rule_lib],
  include_directories : include_directories('.'),
  dependencies : [cjson_dep, png_dep, exrcore_dep, m_dep, http_parser_dep])
