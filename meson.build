project('xsfarm', 'c',
  version : '0.1.0',
  license : 'MIT',
  meson_version : '>=1.0.0',
  default_options : ['c_std=gnu17', 'warning_level=2', 'buildtype=debugoptimized',
                     'b_ndebug=if-release'])

cc = meson.get_compiler('c')
add_project_arguments(cc.get_supported_arguments(['-Wshadow', '-Wno-unused-parameter',
  '-Wstrict-prototypes', '-Wmissing-prototypes', '-fno-math-errno']), language : 'c')
add_project_arguments('-D_GNU_SOURCE', language : 'c')

fs = import('fs')

m_dep = cc.find_library('m')
thread_dep = dependency('threads')
cjson_dep = dependency('libcjson')
png_dep = dependency('libpng')
exrcore_dep = declare_dependency(
  dependencies : cc.find_library('OpenEXRCore-3_1', has_headers : ['OpenEXR/openexr.h']),
  include_directories : include_directories('/usr/include/OpenEXR'))
embree_dep = dependency('embree', method : 'cmake', modules : ['embree'])
assimp_dep = dependency('assimp')
fftw_dep = dependency('fftw3')
http_parser_dep = cc.find_library('http_parser', has_headers : ['http_parser.h'])
sqlite_dep = dependency('sqlite3')
uv_dep = dependency('libuv')

# Includes are written from the repository root ("proto/http.h", "worker/medium.h").
root_inc = include_directories('.')

subdir('proto')
subdir('worker')
subdir('daemon')
subdir('client')
subdir('deploy')
install_subdir('web', install_dir : get_option('datadir') / 'xsfarm')
subdir('tests')
