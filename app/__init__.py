"""NSM Studio's desktop editor (Qt): the document, the 2D and 3D views, docks, workers."""
