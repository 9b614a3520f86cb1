a:
  b: [1, 2.5, x]
  c: {d: true}
  b: 3
