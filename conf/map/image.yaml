# A map from a picture (uavswarm/task/image_map.py): `map=image map.path=field.png [map.cell_pixels=4]`.
# Dark pixels (grey below half the full scale) are obstacles; a block of cell_pixels x cell_pixels
# pixels is one cell, an obstacle when most of its pixels are dark. Row 0 is the top of the image.
kind: image
name: ${stem:${oc.select:map.path,image}}   # the file's stem
path: ???            # .png, .jpg or .jpeg
grid: null
starts: null         # null = every UAV on (0,0); or a list of [row, col], one per UAV
cell_pixels: 1       # pixels per cell side
