base: gins
write: {file: gnss.txt, text: "259218.21 30.5 114.3 20.2 0.3 0.3 0.3\n"}
