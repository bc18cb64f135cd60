base: none
