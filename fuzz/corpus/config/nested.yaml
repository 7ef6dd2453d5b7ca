# Anchors, aliases, block scalars, nested lists and maps, a tag and a complex key.
a: &anchor
  name: |
    two
    lines
  list:
    - [1, 2, 3]
    - {a: 1, b: [x, y]}
b: *anchor
c: !!str 12
map:
  ? [complex, key]
  : value
  a: >-
    folded
    text
list:
  - *anchor
  - - deep
    - - deeper
