"""One frame, one module per stage in run order: variant, assemble, vertex, clip, setup,
bin, raster, shade, resolve; render composes them. Each stage returns a frozen record
the next one takes."""
