# proto/ is two static libraries, so that each binary links only what it speaks.
#
# The wire library: what xsd, xsworker and xsclient say to each other and how. Error codes,
# the vocabulary, the byte buffer, HTTP/1.1 framing over http-parser, the command-line
# parser, JSON field reading, the job, batch and scene schemas, paths under a root, atomic
# file writes, tile checksums and the socket folder rule. Needs only cJSON and http-parser
# (and libc's maths): xsclient links this and nothing else of proto/.
proto_wire_sources = files(
  'error.c',
  'vocab.c',
  'fsutil.c',
  'buf.c',
  'http.c',
  'http_answer.c',
  'args.c',
  'fields.c',
  'jsonpath.c',
  'scene.c',
  'path.c',
  'job.c',
  'batch.c',
  'tilesum.c',
  'sockdir_rule.c',
)
proto_wire_deps = [cjson_dep, http_parser_dep, m_dep]

proto_wire_lib = static_library('xswire', proto_wire_sources,
  include_directories : root_inc,
  dependencies : proto_wire_deps)

proto_wire_dep = declare_dependency(link_with : proto_wire_lib,
  include_directories : root_inc,
  dependencies : proto_wire_deps)

# The image library: float images with named channels and the files that hold them (OpenEXR
# through its C core, PNG previews through libpng), the frame's light-tracing shares and the
# XS-map's per-pixel sample counts. xsd and xsworker link it beside the wire library.
proto_img_sources = files(
  'image.c',
  'exr.c',
  'png.c',
  'lightsum.c',
  'xsmap.c',
)
proto_img_deps = [proto_wire_dep, png_dep, exrcore_dep, m_dep]

proto_img_lib = static_library('xsimg', proto_img_sources,
  dependencies : proto_img_deps)

proto_img_dep = declare_dependency(link_with : proto_img_lib,
  dependencies : proto_img_deps)

# Both, for the daemon, the worker and the tests of proto/.
proto_dep = declare_dependency(dependencies : [proto_wire_dep, proto_img_dep])
