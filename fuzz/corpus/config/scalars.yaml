# Every scalar kind the accessors convert: strings, booleans, numbers, choices.
name: "quoted \n text"
a: 0.5
b: -1
c: on
list: [1, 2.5e3, -0x10, .inf, .nan, 1_000, ~, yes]
map: {a: off, b: "1", c: 'x'}
