# An office floor, six rooms off a corridor (scripts/make_maps.py): map_server format.
image: office.png
resolution: 0.5
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
