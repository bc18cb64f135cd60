base: gins
write: {file: truth.nav, text: "2347 259218.5 30.5 114.3 20.0 0 0 0 0 0 0\n"}
