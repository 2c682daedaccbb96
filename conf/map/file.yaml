# A user map read from a file: `map=file map.path=my_field.txt`.
# ASCII ('.' free, '#' obstacle) or the authors' numeric format (rows of 0/1, 1 = free).
name: ${stem:${oc.select:map.path,file}}   # the file's stem
path: ???
grid: null
starts: null  # null = every UAV on (0,0); or a list of [row, col], one per UAV
