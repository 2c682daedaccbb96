# A field on the Earth (uavswarm/task/geo.py): `map=geo map.path=docs/examples/field.geojson map.cell_size=20`.
# The area is a GeoJSON or KML polygon in WGS84 [lon, lat]; features with "role": "no-fly" are no-fly
# zones. A cell is free when at least min_fraction of it lies in the area and outside every no-fly zone.
kind: geo
name: ${stem:${oc.select:map.path,geo}}   # the file's stem
path: ???            # .geojson, .json or .kml
grid: null
starts: null         # unused: every UAV starts at map.launch
cell_size: null      # metres; or footprint (+ overlap)
footprint: null      # camera footprint across track, metres on the ground
overlap: null        # side overlap in [0, 1): cell = footprint x (1 - overlap)
heading: auto        # compass bearing of the columns in degrees (90 = east), or auto
launch: null         # [lon, lat] (or one per UAV); null = the file's Point feature with "role": "launch"
no_fly: null         # a second GeoJSON/KML file whose polygons are all no-fly
min_fraction: 0.5    # share of a cell that must be flyable for it to be free, in (0, 1]
