# The office of scenarios/office.yaml (decimetres), its walls rasterised to cells of
# 0.125 dm (a cell is occupied when it meets a wall).
# Made by: PYTHONPATH=. python bench/maps.py --write-office-grid
image: office_grid.pgm
mode: trinary
resolution: 0.125
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
