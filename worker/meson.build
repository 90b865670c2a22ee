worker_sources = files(
  'density.c',
  'noise.c',
  'grid.c',
  'majorant.c',
  'majorant_auto.c',
  'xform.c',
  'mesh.c',
  'geometry.c',
  'bsdf.c',
  'light.c',
  'light_tree.c',
  'medium.c',
  'world.c',
  'integrator.c',
  'integrator_ref.c',
  'render.c',
  'cli.c',
  'cli_render.c',
  'cli_saliency.c',
  'snapshot.c',
  'parallel.c',
  'saliency.c',
  'prepass.c',
  'cli_prepass.c',
  'tile.c',
  'cli_serve.c',
  'serve_proto.c',
  'metrics.c',
  'metric_flip.c',
  'metric_vdp.c',
  'cli_compare.c',
)

worker_lib = static_library('xsworker', worker_sources,
  dependencies : [proto_dep, embree_dep, assimp_dep, fftw_dep, thread_dep, m_dep])

worker_dep = declare_dependency(link_with : worker_lib,
  include_directories : include_directories('.'),
  dependencies : [proto_dep, embree_dep, assimp_dep, fftw_dep, thread_dep, m_dep])

xsworker = executable('xsworker', 'main.c', dependencies : [worker_dep], install : true)
