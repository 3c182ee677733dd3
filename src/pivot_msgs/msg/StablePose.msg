# A stable resting pose of a part: a facet F of its convex hull on which it rests when the
# gravity direction in the part frame q equals F's outward normal n_F.
# Part frame P: the mesh file's axes and origin, scaled to metres.

uint32 id                                 # pose id (stable poses sorted by probability, see README)
geometry_msgs/Vector3 normal              # outward unit normal n_F of the support facet, part frame [1]
geometry_msgs/Point[] support_polygon     # facet vertices, counter-clockwise about normal, part frame [m]
float64 com_height                        # height of the centre of gravity above the table [m]
float64 stability_margin                  # distance of the projected COG to the facet boundary [m]
float64 probability                       # quasi-static probability under a random drop [0..1]
bool has_probability                      # false until the probability is computed
