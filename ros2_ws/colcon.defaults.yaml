# colcon defaults for this workspace (COLCON_DEFAULTS_FILE, set by bootstrap.sh).
# Paths (base/build/install/log) are passed explicitly by bootstrap.sh.
build:
  # ament_python packages are installed in develop mode with their package dir symlinked:
  # editing or adding a .py module needs no rebuild (console_scripts/data files do)
  symlink-install: true
