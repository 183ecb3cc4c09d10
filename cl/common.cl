// Shared prelude of every gsscale program (prepended by the program cache): constants and small helpers.
#define GSS_TILE 16
