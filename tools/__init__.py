"""Developer scripts that render with pyvista (kept out of nsm_core, which never imports it)."""
