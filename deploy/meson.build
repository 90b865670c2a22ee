# `meson install`: the binaries install from their own folders (install : true); here the
# systemd unit (ExecStart and Documentation moved under the chosen prefix) and, as
# documentation, the example config and deploy/README.md.
prefix = get_option('prefix')
sed = find_program('sed')
xsd_unit = custom_target('xsd.service',
  input : 'xsd.service',
  output : 'xsd.service',
  command : [sed, '-e', 's|/usr/local/|' + prefix + '/|g', '@INPUT@'],
  capture : true,
  install : true,
  install_dir : prefix / 'lib' / 'systemd' / 'system')
install_data('xsd.conf.example', 'README.md',
  install_dir : get_option('datadir') / 'doc' / 'xsfarm')
