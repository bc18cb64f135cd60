base: gins
write: {file: gnss.txt, text: "259218.2 30.5 114.3 20.2 0.3 0.3 0.3\n259218.4 30.5 114.3 nan 0.3 0.3 0.3\n"}
