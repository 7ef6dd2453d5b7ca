# Faults the loader must name: a duplicate key, an unknown key, an unclosed flow list.
a: 1
a: 2
unknown: 3
map: {a: [1, 2, 3
