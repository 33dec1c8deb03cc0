# The access point map (estimated by wifi_graph_node, or the truth from the simulator).
std_msgs/Header header
AccessPointEstimate[] aps
